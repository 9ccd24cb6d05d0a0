<?xml version="1.0"?>
<!-- A 7.4 kg link declaring 128 kg m^2 (a unit slip): a radius of gyration of 4.2 m. -->
<robot name="corpus">
  <link name="base"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14" upper="3.14" effort="100.0" velocity="20.0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0.2 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.4 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14" upper="3.14" effort="100.0" velocity="20.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0.2 0"/>
      <mass value="7.4"/>
      <inertia ixx="128" ixy="0" ixz="0" iyy="12.8" iyz="0" izz="128"/>
    </inertial>
  </link>
</robot>
