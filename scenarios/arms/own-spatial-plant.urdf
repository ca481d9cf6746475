<?xml version="1.0"?>
<!-- The worked example's spatial arm (scenarios/own-spatial-plant.toml) as its user knows it
     from the drawings: the kinematics of the third party's anthropomorphic arm
     (tests/third_party/misfit_arm.py, layout = 1: joint 1 turns about the vertical y axis,
     joints 2 and 3 about z, each link 0.157 m down its joint's -y at q = 0), its inertials
     guessed (0.5 kg and 1e-3 kg.m2 every link, the centre of mass half-way) and its friction
     unknown (none). `armsim identify` fits the rest; the maker's own description is
     tests/third_party/misfit_arm_anthropomorphic.urdf. Gravity is along -y: the scenario sets
     it beside the URDF. -->
<robot name="own_spatial_plant">
  <link name="base"/>
  <joint name="yaw" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="2.3" velocity="3" lower="-3.14" upper="3.14"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.0785 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 -0.157 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="2.3" velocity="3" lower="-3.14" upper="3.14"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 -0.0785 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -0.157 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="2.3" velocity="3" lower="-3.14" upper="3.14"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 -0.0785 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>
    </inertial>
  </link>
</robot>
