<?xml version="1.0"?>
<!-- An anthropomorphic arm, the most common three-joint layout: a base yaw (about z) under a
     shoulder and an elbow that pitch (about y), gravity along -z. The column, the upper arm and
     the forearm are solid cylinders of the thesis's sizes (0.275 kg, 0.157 m), the forearm with
     a 0.1 kg gripper fixed at its end (merged into it). Joint damping 0.02 N.m.s/rad, a gear's
     viscous friction. At zero the upper arm and forearm point along +x. -->
<robot name="anthropomorphic_arm">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/>
    <child link="pedestal"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
  <link name="pedestal">
    <inertial>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>
    </inertial>
  </link>
  <joint name="base_yaw" type="revolute">
    <parent link="pedestal"/>
    <child link="column"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.02" friction="0"/>
    <limit effort="2.3" velocity="3.2" lower="-3.1416" upper="3.1416"/>
  </joint>
  <link name="column">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.3"/>
      <!-- a cylinder of radius 0.02 m and height 0.1 m along z -->
      <inertia ixx="2.8e-4" ixy="0" ixz="0" iyy="2.8e-4" iyz="0" izz="6e-5"/>
    </inertial>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="column"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0.02" friction="0"/>
    <limit effort="2.3" velocity="3.2" lower="-3.1416" upper="3.1416"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <!-- a cylinder of radius 0.015 m along x, its axis turned from z by pitch pi/2 -->
      <origin xyz="0.0785 0 0" rpy="0 1.5707963267948966 0"/>
      <mass value="0.275"/>
      <inertia ixx="5.80e-4" ixy="0" ixz="0" iyy="5.80e-4" iyz="0" izz="3.09e-5"/>
    </inertial>
  </link>
  <joint name="elbow_pitch" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.157 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0.02" friction="0"/>
    <limit effort="2.3" velocity="3.2" lower="-3.1416" upper="3.1416"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.0785 0 0" rpy="0 1.5707963267948966 0"/>
      <mass value="0.275"/>
      <inertia ixx="5.80e-4" ixy="0" ixz="0" iyy="5.80e-4" iyz="0" izz="3.09e-5"/>
    </inertial>
  </link>
  <joint name="wrist_mount" type="fixed">
    <parent link="forearm"/>
    <child link="gripper"/>
    <origin xyz="0.157 0 0" rpy="0 0 0.3"/>
  </joint>
  <link name="gripper">
    <inertial>
      <origin xyz="0.02 0.005 0" rpy="0.2 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2e-5" ixy="1e-6" ixz="0" iyy="3e-5" iyz="0" izz="3.5e-5"/>
    </inertial>
  </link>
</robot>
