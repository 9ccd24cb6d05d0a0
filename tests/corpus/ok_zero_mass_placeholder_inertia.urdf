<?xml version="1.0"?>
<!-- A zero-mass link with a placeholder inertia fixed to a moving link, as pybullet's
     franka_panda/panda.urdf has panda_link8 and panda_grasptarget (mass 0, ixx = iyy = izz = 0.1).
     A body without mass has no rotational inertia: a massless frame, its inertia dropped. -->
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
  <joint name="flange_joint" type="fixed">
    <parent link="link2"/>
    <child link="flange"/>
    <origin xyz="0 0.3 0"/>
  </joint>
  <link name="flange">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
</robot>
