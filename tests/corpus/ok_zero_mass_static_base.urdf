<?xml version="1.0"?>
<!-- A simulator's static base and stand: <mass value="0"> with a non-zero inertia on
     links welded to the world. Taken as massless, with one warning naming both. -->
<robot name="corpus">
  <link name="base">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <joint name="stand_joint" type="fixed">
    <parent link="base"/>
    <child link="stand"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="stand">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="stand"/>
    <child link="link1"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14" upper="3.14" effort="100.0" velocity="20.0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0.2 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-09" ixy="0" ixz="0" iyy="1e-09" iyz="0" izz="1e-09"/>
    </inertial>
  </link>
</robot>
