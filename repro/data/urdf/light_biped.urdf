<?xml version="1.0"?>
<!--
  LIGHT VARIANT of ranger_max.urdf, identical except for every link's mass and inertia, all scaled
  by 0.15 (total 52.4 kg -> 7.86 kg, near the 5-8.4 kg published for Cornell's Ranger; pelvis
  24 -> 3.6 kg, each leg 14.2 -> 2.13 kg, so legs vs pelvis keep the biped's proportions). Geometry,
  COM positions, joints, limits and shapes are unchanged, so inertia scales with mass; the lumped
  armature scales too (0.015-0.03 kg m^2 instead of 0.1-0.2), which lowers the joint-space inertia
  and forces a shorter physics step at the paper's kp 2000 / kd 100 (light_biped.toml). Why:
  hypothesis H4 (docs/fidelity.md); checks in tests/test_robots.py.

  Ranger Max (Cornell Tik-Tok) with added hip yaw and ankle roll: simulation model for the paper's
  Section IV.A biped. Link table, armature rationale and the PD-stability checks: docs/robots.md.
  Frame: x forward, y left, z up; zero joint angles = standing straight,
  legs vertical, soles flat (the paper's zero). Joint limits = the paper's ranges.
  Sign conventions (right-hand rule about the stated axis):
    hip_yaw   axis +z : positive turns the leg (toe) to the left (+y)
    hip_roll  axis +x : positive swings the foot toward +y (left): abduction for L, adduction for R
    hip_pitch axis -y : positive swings the thigh forward (flexion)
    knee      axis -y : negative bends the knee (shank goes backward)
    ankle_roll  axis +x : positive raises the +y (left) edge of the sole
    ankle_pitch axis -y : positive lifts the toes (dorsiflexion)
  Armature: PyBullet has no rotor (reflected) inertia, so each joint's armature is lumped into the
  inertia of the link it drives about the joint axis (the other two axes get half of it, which keeps
  the triangle inequality). Values (kg m^2): hip_yaw 0.1, hip_roll 0.1, hip_pitch 0.2, knee 0.2, ankle_roll 0.1, ankle_pitch 0.15.
  Load with p.URDF_USE_INERTIA_FROM_FILE (otherwise PyBullet recomputes inertia from the shapes and
  the armature is lost) and p.URDF_USE_IMPLICIT_CYLINDER.
-->
<robot name="ranger_max_light">
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="blue"><color rgba="0.2 0.3 0.8 1"/></material>
  <material name="red"><color rgba="0.8 0.25 0.2 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <link name="pelvis">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="3.600000"/>
      <inertia ixx="0.10572000" ixy="0" ixz="0" iyy="0.08700000" iyz="0" izz="0.04272000"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <geometry><box size="0.2000 0.3200 0.5000"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <geometry><box size="0.2000 0.3200 0.5000"/></geometry>
    </collision>
  </link>
  <link name="L_hip_yaw_link">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.0350" rpy="0 0 0"/>
      <mass value="0.225000"/>
      <inertia ixx="0.00773250" ixy="0" ixz="0" iyy="0.00773250" iyz="0" izz="0.01528125"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 -0.0350" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0500" length="0.0700"/></geometry>
      <material name="blue"/>
    </visual>
  </link>
  <joint name="L_hip_yaw_joint" type="revolute">
    <parent link="pelvis"/>
    <child link="L_hip_yaw_link"/>
    <origin xyz="0.0000 0.1000 -0.2500" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="200" velocity="20"/>
  </joint>
  <link name="L_hip_roll_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.225000"/>
      <inertia ixx="0.01524000" ixy="0" ixz="0" iyy="0.00780750" iyz="0" izz="0.00780750"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <geometry><box size="0.1000 0.0800 0.0800"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <joint name="L_hip_roll_joint" type="revolute">
    <parent link="L_hip_yaw_link"/>
    <child link="L_hip_roll_link"/>
    <origin xyz="0.0000 0.0000 -0.0700" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.523599" upper="0.523599" effort="200" velocity="20"/>
  </joint>
  <link name="L_thigh">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <mass value="0.900000"/>
      <inertia ixx="0.02768070" ixy="0" ixz="0" iyy="0.04268055" iyz="0" izz="0.01636125"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0550" length="0.3800"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0550" length="0.3800"/></geometry>
    </collision>
  </link>
  <joint name="L_hip_pitch_joint" type="revolute">
    <parent link="L_hip_roll_link"/>
    <child link="L_thigh"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.047198" upper="2.094395" effort="200" velocity="20"/>
  </joint>
  <link name="L_shank">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <mass value="0.525000"/>
      <inertia ixx="0.02226585" ixy="0" ixz="0" iyy="0.03726585" iyz="0" izz="0.01553160"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0450" length="0.3600"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0450" length="0.3600"/></geometry>
    </collision>
  </link>
  <joint name="L_knee_joint" type="revolute">
    <parent link="L_thigh"/>
    <child link="L_shank"/>
    <origin xyz="0.0000 0.0000 -0.4000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.967060" upper="0.174533" effort="200" velocity="20"/>
  </joint>
  <link name="L_ankle_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.075000"/>
      <inertia ixx="0.01504500" ixy="0" ixz="0" iyy="0.00754500" iyz="0" izz="0.00754500"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <geometry><box size="0.0600 0.0600 0.0600"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <joint name="L_ankle_roll_joint" type="revolute">
    <parent link="L_shank"/>
    <child link="L_ankle_link"/>
    <origin xyz="0.0000 0.0000 -0.4000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.523599" upper="0.523599" effort="200" velocity="20"/>
  </joint>
  <link name="L_foot">
    <inertial>
      <origin xyz="0.0400 0.0000 -0.0450" rpy="0 0 0"/>
      <mass value="0.180000"/>
      <inertia ixx="0.01145550" ixy="0" ixz="0" iyy="0.02338800" iyz="0" izz="0.01229550"/>
    </inertial>
    <visual>
      <origin xyz="0.0400 0.0000 -0.0450" rpy="0 0 0"/>
      <geometry><box size="0.2400 0.1100 0.0400"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0400 0.0000 -0.0450" rpy="0 0 0"/>
      <geometry><box size="0.2400 0.1100 0.0400"/></geometry>
    </collision>
    <contact>
      <lateral_friction value="1.0"/>
    </contact>
  </link>
  <joint name="L_ankle_pitch_joint" type="revolute">
    <parent link="L_ankle_link"/>
    <child link="L_foot"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.047198" upper="1.047198" effort="200" velocity="20"/>
  </joint>
  <link name="R_hip_yaw_link">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.0350" rpy="0 0 0"/>
      <mass value="0.225000"/>
      <inertia ixx="0.00773250" ixy="0" ixz="0" iyy="0.00773250" iyz="0" izz="0.01528125"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 -0.0350" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0500" length="0.0700"/></geometry>
      <material name="red"/>
    </visual>
  </link>
  <joint name="R_hip_yaw_joint" type="revolute">
    <parent link="pelvis"/>
    <child link="R_hip_yaw_link"/>
    <origin xyz="0.0000 -0.1000 -0.2500" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="200" velocity="20"/>
  </joint>
  <link name="R_hip_roll_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.225000"/>
      <inertia ixx="0.01524000" ixy="0" ixz="0" iyy="0.00780750" iyz="0" izz="0.00780750"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <geometry><box size="0.1000 0.0800 0.0800"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <joint name="R_hip_roll_joint" type="revolute">
    <parent link="R_hip_yaw_link"/>
    <child link="R_hip_roll_link"/>
    <origin xyz="0.0000 0.0000 -0.0700" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.523599" upper="0.523599" effort="200" velocity="20"/>
  </joint>
  <link name="R_thigh">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <mass value="0.900000"/>
      <inertia ixx="0.02768070" ixy="0" ixz="0" iyy="0.04268055" iyz="0" izz="0.01636125"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0550" length="0.3800"/></geometry>
      <material name="red"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0550" length="0.3800"/></geometry>
    </collision>
  </link>
  <joint name="R_hip_pitch_joint" type="revolute">
    <parent link="R_hip_roll_link"/>
    <child link="R_thigh"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.047198" upper="2.094395" effort="200" velocity="20"/>
  </joint>
  <link name="R_shank">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <mass value="0.525000"/>
      <inertia ixx="0.02226585" ixy="0" ixz="0" iyy="0.03726585" iyz="0" izz="0.01553160"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0450" length="0.3600"/></geometry>
      <material name="red"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0450" length="0.3600"/></geometry>
    </collision>
  </link>
  <joint name="R_knee_joint" type="revolute">
    <parent link="R_thigh"/>
    <child link="R_shank"/>
    <origin xyz="0.0000 0.0000 -0.4000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.967060" upper="0.174533" effort="200" velocity="20"/>
  </joint>
  <link name="R_ankle_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.075000"/>
      <inertia ixx="0.01504500" ixy="0" ixz="0" iyy="0.00754500" iyz="0" izz="0.00754500"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <geometry><box size="0.0600 0.0600 0.0600"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <joint name="R_ankle_roll_joint" type="revolute">
    <parent link="R_shank"/>
    <child link="R_ankle_link"/>
    <origin xyz="0.0000 0.0000 -0.4000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.523599" upper="0.523599" effort="200" velocity="20"/>
  </joint>
  <link name="R_foot">
    <inertial>
      <origin xyz="0.0400 0.0000 -0.0450" rpy="0 0 0"/>
      <mass value="0.180000"/>
      <inertia ixx="0.01145550" ixy="0" ixz="0" iyy="0.02338800" iyz="0" izz="0.01229550"/>
    </inertial>
    <visual>
      <origin xyz="0.0400 0.0000 -0.0450" rpy="0 0 0"/>
      <geometry><box size="0.2400 0.1100 0.0400"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0400 0.0000 -0.0450" rpy="0 0 0"/>
      <geometry><box size="0.2400 0.1100 0.0400"/></geometry>
    </collision>
    <contact>
      <lateral_friction value="1.0"/>
    </contact>
  </link>
  <joint name="R_ankle_pitch_joint" type="revolute">
    <parent link="R_ankle_link"/>
    <child link="R_foot"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.047198" upper="1.047198" effort="200" velocity="20"/>
  </joint>
</robot>
