<?xml version="1.0"?>
<!-- The thesis's planar arm (docs/model.md §1, §4): three links of 0.275 kg and 0.157 m, each a
     uniform rod (centre of mass at half its length, I = m l²/12 = 5.6487e-4 kg.m² across it,
     none along it), in the vertical x-z plane. The joints turn about -y, so that a positive
     angle is counter-clockwise seen as the thesis draws it; at zero the arm hangs down (-z),
     under URDF's gravity along -z. The thesis's dissipation (mu = 0.15 N.m.s/rad on the absolute
     link speeds) is not a joint damping, so it is not in this file: it is the controller's and
     the plant's damping matrix (docs/interface.md). -->
<robot name="thesis_arm">
  <link name="base"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="2.3" velocity="3.2" lower="-3.1416" upper="3.1416"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.0785" rpy="0 0 0"/>
      <mass value="0.275"/>
      <inertia ixx="5.6487e-4" ixy="0" ixz="0" iyy="5.6487e-4" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 -0.157" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="2.3" velocity="3.2" lower="-3.1416" upper="3.1416"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 -0.0785" rpy="0 0 0"/>
      <mass value="0.275"/>
      <inertia ixx="5.6487e-4" ixy="0" ixz="0" iyy="5.6487e-4" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 -0.157" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="2.3" velocity="3.2" lower="-3.1416" upper="3.1416"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 -0.0785" rpy="0 0 0"/>
      <mass value="0.275"/>
      <inertia ixx="5.6487e-4" ixy="0" ixz="0" iyy="5.6487e-4" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link3"/>
    <child link="tip"/>
    <origin xyz="0 0 -0.157" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
