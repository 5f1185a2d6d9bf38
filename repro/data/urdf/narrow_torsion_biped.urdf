<?xml version="1.0"?>
<!--
  NARROW TORSIONAL-FRICTION SOLES VARIANT of ranger_max.urdf: the narrow soles of
  ranger_max_narrow_feet.urdf (0.24 x 0.06 m instead of 0.24 x 0.11 m, foot inertia recomputed) with
  the torsional friction of torsion_biped.urdf (spinning_friction 0.05 m in each foot's <contact>);
  its robot table (repro/data/robots/narrow_torsion_biped.toml) turns on Bullet's friction cone.
  Why: on the narrow soles the stepping feedforward alone falls, as the paper says it does; the
  torsional grip removes the yaw drift of the rocking rigid soles without changing the reward.
  docs/robots.md; checks in tests/test_robots.py.
-->
<robot name="ranger_max_narrow_torsion_feet">
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="blue"><color rgba="0.2 0.3 0.8 1"/></material>
  <material name="red"><color rgba="0.8 0.25 0.2 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <link name="pelvis">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="24.0000"/>
      <inertia ixx="0.704800" ixy="0" ixz="0" iyy="0.580000" iyz="0" izz="0.284800"/>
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
      <mass value="1.5000"/>
      <inertia ixx="0.051550" ixy="0" ixz="0" iyy="0.051550" iyz="0" izz="0.101875"/>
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
      <mass value="1.5000"/>
      <inertia ixx="0.101600" ixy="0" ixz="0" iyy="0.052050" iyz="0" izz="0.052050"/>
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
      <mass value="6.0000"/>
      <inertia ixx="0.184538" ixy="0" ixz="0" iyy="0.284537" iyz="0" izz="0.109075"/>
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
      <mass value="3.5000"/>
      <inertia ixx="0.148439" ixy="0" ixz="0" iyy="0.248439" iyz="0" izz="0.103544"/>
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
      <mass value="0.5000"/>
      <inertia ixx="0.100300" ixy="0" ixz="0" iyy="0.050300" iyz="0" izz="0.050300"/>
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
      <mass value="1.2000"/>
      <inertia ixx="0.075520" ixy="0" ixz="0" iyy="0.155920" iyz="0" izz="0.081120"/>
    </inertial>
    <visual>
      <origin xyz="0.0400 0.0000 -0.0450" rpy="0 0 0"/>
      <geometry><box size="0.2400 0.0600 0.0400"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0400 0.0000 -0.0450" rpy="0 0 0"/>
      <geometry><box size="0.2400 0.0600 0.0400"/></geometry>
    </collision>
    <contact>
      <lateral_friction value="1.0"/>
      <spinning_friction value="0.05"/>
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
      <mass value="1.5000"/>
      <inertia ixx="0.051550" ixy="0" ixz="0" iyy="0.051550" iyz="0" izz="0.101875"/>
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
      <mass value="1.5000"/>
      <inertia ixx="0.101600" ixy="0" ixz="0" iyy="0.052050" iyz="0" izz="0.052050"/>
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
      <mass value="6.0000"/>
      <inertia ixx="0.184538" ixy="0" ixz="0" iyy="0.284537" iyz="0" izz="0.109075"/>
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
      <mass value="3.5000"/>
      <inertia ixx="0.148439" ixy="0" ixz="0" iyy="0.248439" iyz="0" izz="0.103544"/>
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
      <mass value="0.5000"/>
      <inertia ixx="0.100300" ixy="0" ixz="0" iyy="0.050300" iyz="0" izz="0.050300"/>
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
      <mass value="1.2000"/>
      <inertia ixx="0.075520" ixy="0" ixz="0" iyy="0.155920" iyz="0" izz="0.081120"/>
    </inertial>
    <visual>
      <origin xyz="0.0400 0.0000 -0.0450" rpy="0 0 0"/>
      <geometry><box size="0.2400 0.0600 0.0400"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0400 0.0000 -0.0450" rpy="0 0 0"/>
      <geometry><box size="0.2400 0.0600 0.0400"/></geometry>
    </collision>
    <contact>
      <lateral_friction value="1.0"/>
      <spinning_friction value="0.05"/>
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
