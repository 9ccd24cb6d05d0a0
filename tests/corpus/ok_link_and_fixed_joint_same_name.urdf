<?xml version="1.0"?>
<!-- A fixed joint with the name of a link (legal URDF: joints and links are named
     apart). Pinocchio 4.1's buildReducedModel looked frames up by name alone and failed
     ("Several frames match the filter") as soon as a joint was locked. -->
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
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.02"/>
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
      <origin xyz="0 0.15 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.008" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.008"/>
    </inertial>
  </link>
  <joint name="link2" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0 0.3 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0 0.05 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
</robot>
