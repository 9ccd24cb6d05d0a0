<?xml version="1.0"?>
<!-- The last link's mass sits on its joint's axis with no inertia about it (a point
     mass on the axis), so that joint moves no inertia and M(q) is singular everywhere. -->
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
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.4 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="100.0" velocity="20.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0.1 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
</robot>
