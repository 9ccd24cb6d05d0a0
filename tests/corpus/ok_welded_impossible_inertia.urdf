<?xml version="1.0"?>
<!-- Links welded to the base with inertias no rigid body has (one not positive
     semi-definite, one breaking the triangle inequality): they cannot enter M(q),
     so nothing is said about them. -->
<robot name="corpus">
  <link name="base">
    <inertial>
      <mass value="5"/>
      <inertia ixx="-0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <joint name="pedestal_joint" type="fixed">
    <parent link="base"/>
    <child link="pedestal"/>
  </joint>
  <link name="pedestal">
    <inertial>
      <mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.5"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="pedestal"/>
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
