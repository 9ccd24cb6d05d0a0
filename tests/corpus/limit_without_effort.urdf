<?xml version="1.0"?>
<!-- A revolute joint whose <limit> gives the range but no effort or velocity (ManiSkill's Koch
     arm): URDF requires both, and urdfdom refuses the file without them. -->
<robot name="corpus">
  <link name="base"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14" upper="3.14" effort="100.0" velocity="20.0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0.2 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="r_elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.4 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.262" upper="1.85"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0.15 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.008" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.008"/>
    </inertial>
  </link>
</robot>
