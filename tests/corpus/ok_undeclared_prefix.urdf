<?xml version="1.0"?>
<!-- Foreign extensions in a namespace prefix the file never declares (no xmlns:drake),
     as simulators' bundled models have: accepted and ignored. -->
<robot name="corpus" drake:version="1">
  <link name="base"/>
  <joint name="joint1" type="revolute" drake:rotor_inertia="0.01">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14" upper="3.14" effort="100.0" velocity="20.0"/>
    <drake:gear_ratio value="100"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0.2 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-09" ixy="0" ixz="0" iyy="1e-09" iyz="0" izz="1e-09"/>
    </inertial>
    <collision>
      <geometry><sphere radius="0.02"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="0.5"/></drake:proximity_properties>
    </collision>
  </link>
  <gz:plugin filename="libfoo.so"/>
</robot>
