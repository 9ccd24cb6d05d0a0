<?xml version="1.0"?>
<!-- A <material> that holds only a <texture> whose file is not there (Trossen's
     interbotix_black, as rtb-data ships it). urdfdom refuses a material with neither colour nor
     texture, so dropping the texture alone refused the whole robot. -->
<robot name="corpus">
  <material name="painted">
    <texture filename="package://no_such_package/meshes/paint.png"/>
  </material>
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
      <mass value="0.5"/>
      <inertia ixx="1e-03" ixy="0" ixz="0" iyy="1e-03" iyz="0" izz="1e-03"/>
    </inertial>
    <visual>
      <geometry><box size="0.05 0.4 0.05"/></geometry>
      <material name="painted"/>
    </visual>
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
      <mass value="0.5"/>
      <inertia ixx="1e-03" ixy="0" ixz="0" iyy="1e-03" iyz="0" izz="1e-03"/>
    </inertial>
    <visual>
      <geometry><box size="0.05 0.4 0.05"/></geometry>
      <material name="decal"><texture filename="decal.png"/></material>
    </visual>
  </link>
</robot>
