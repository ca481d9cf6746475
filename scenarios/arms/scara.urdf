<?xml version="1.0"?>
<!-- A SCARA-like arm: three joints about vertical axes, so gravity does no work (G = 0) and
     the motors only accelerate and brake. Two arms of 0.2 m and 0.15 m and a wrist, with joint
     damping 0.01 N.m.s/rad. The arms are boxes with their centres of mass off the line between
     the joints (cables and motors on one side). -->
<robot name="scara_arm">
  <link name="base"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="arm1"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.01"/>
    <limit effort="2.3" velocity="3.2" lower="-2.6" upper="2.6"/>
  </joint>
  <link name="arm1">
    <inertial>
      <origin xyz="0.1 0.005 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="1.2e-4" ixy="0" ixz="0" iyy="1.4e-3" iyz="0" izz="1.4e-3"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="arm1"/>
    <child link="arm2"/>
    <origin xyz="0.2 0 0.03" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.01"/>
    <limit effort="2.3" velocity="3.2" lower="-2.6" upper="2.6"/>
  </joint>
  <link name="arm2">
    <inertial>
      <origin xyz="0.075 -0.004 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="8e-5" ixy="0" ixz="0" iyy="6.2e-4" iyz="0" izz="6.2e-4"/>
    </inertial>
  </link>
  <joint name="wrist" type="continuous">
    <parent link="arm2"/>
    <child link="tool"/>
    <origin xyz="0.15 0 -0.02" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.01"/>
    <limit effort="2.3" velocity="6.0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0.01 0 -0.03" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="5e-5" ixy="0" ixz="0" iyy="5e-5" iyz="0" izz="2e-5"/>
    </inertial>
  </link>
</robot>
