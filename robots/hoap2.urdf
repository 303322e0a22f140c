<?xml version="1.0"?>
<!-- HOAP-2 upper body for pbdqp: numbers from DESIGN.md section 3 (Webots HOAP-2 model, HOAP-3 manual).
     Metres and radians, REP-103 (x forward, y left, z up), origin on the waist-pitch axis, pelvis fixed.
     At zero both arms point straight forward; shoulder pitch +pi/2 hangs an arm down. -->
<robot name="hoap2">
  <link name="pelvis">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual>
      <origin xyz="-0.02 0 -0.04" rpy="0 0 0"/>
      <geometry><box size="0.08 0.14 0.06"/></geometry>
      <material name="blue"><color rgba="0.25 0.3 0.6 1"/></material>
    </visual>
  </link>
  <joint name="torso_pitch" type="revolute">
    <parent link="pelvis"/>
    <child link="chest"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.0175" upper="1.5708" effort="2.0" velocity="6.0"/>
  </joint>
  <link name="chest">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual>
      <origin xyz="-0.035 0 0.06" rpy="0 0 0"/>
      <geometry><box size="0.08 0.16 0.12"/></geometry>
      <material name="white"><color rgba="0.85 0.85 0.9 1"/></material>
    </visual>
    <visual>
      <origin xyz="-0.03 0 0.165" rpy="0 0 0"/>
      <geometry><box size="0.07 0.07 0.07"/></geometry>
      <material name="white"><color rgba="0.85 0.85 0.9 1"/></material>
    </visual>
  </link>
  <joint name="r_shoulder_pitch" type="revolute">
    <parent link="chest"/>
    <child link="r_shoulder_pitch_link"/>
    <origin xyz="-0.034 -0.0995 0.090" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5882" upper="2.6354" effort="2.0" velocity="6.0"/>
  </joint>
  <link name="r_shoulder_pitch_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="blue"><color rgba="0.25 0.3 0.6 1"/></material>
    </visual>
  </link>
  <joint name="r_shoulder_roll" type="revolute">
    <parent link="r_shoulder_pitch_link"/>
    <child link="r_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6755" upper="0.0175" effort="2.0" velocity="6.0"/>
  </joint>
  <link name="r_shoulder_roll_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  </link>
  <joint name="r_shoulder_yaw" type="revolute">
    <parent link="r_shoulder_roll_link"/>
    <child link="r_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5882" upper="1.5882" effort="2.0" velocity="6.0"/>
  </joint>
  <link name="r_upper_arm">
    <inertial><origin xyz="0 0 0"/><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual>
      <origin xyz="0.0505 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.016" length="0.101"/></geometry>
      <material name="grey"><color rgba="0.8 0.8 0.85 1"/></material>
    </visual>
  </link>
  <joint name="r_elbow" type="revolute">
    <parent link="r_upper_arm"/>
    <child link="r_forearm"/>
    <origin xyz="0.101 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0071" upper="0.0175" effort="2.0" velocity="6.0"/>
  </joint>
  <link name="r_forearm">
    <inertial><origin xyz="0 0 0"/><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual>
      <origin xyz="0.06 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.014" length="0.12"/></geometry>
      <material name="grey"><color rgba="0.8 0.8 0.85 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.016"/></geometry>
      <material name="blue"><color rgba="0.25 0.3 0.6 1"/></material>
    </visual>
  </link>
  <joint name="r_hand_joint" type="fixed">
    <parent link="r_forearm"/>
    <child link="r_hand"/>
    <origin xyz="0.120 0 0" rpy="0 0 0"/>
  </joint>
  <link name="r_hand">
    <inertial><origin xyz="0 0 0"/><mass value="0.05"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.02 0.03"/></geometry>
      <material name="orange"><color rgba="0.9 0.6 0.2 1"/></material>
    </visual>
  </link>
  <joint name="l_shoulder_pitch" type="revolute">
    <parent link="chest"/>
    <child link="l_shoulder_pitch_link"/>
    <origin xyz="-0.034 0.0995 0.090" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5882" upper="2.6354" effort="2.0" velocity="6.0"/>
  </joint>
  <link name="l_shoulder_pitch_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="blue"><color rgba="0.25 0.3 0.6 1"/></material>
    </visual>
  </link>
  <joint name="l_shoulder_roll" type="revolute">
    <parent link="l_shoulder_pitch_link"/>
    <child link="l_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="1.6755" effort="2.0" velocity="6.0"/>
  </joint>
  <link name="l_shoulder_roll_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  </link>
  <joint name="l_shoulder_yaw" type="revolute">
    <parent link="l_shoulder_roll_link"/>
    <child link="l_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5882" upper="1.5882" effort="2.0" velocity="6.0"/>
  </joint>
  <link name="l_upper_arm">
    <inertial><origin xyz="0 0 0"/><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual>
      <origin xyz="0.0505 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.016" length="0.101"/></geometry>
      <material name="grey"><color rgba="0.8 0.8 0.85 1"/></material>
    </visual>
  </link>
  <joint name="l_elbow" type="revolute">
    <parent link="l_upper_arm"/>
    <child link="l_forearm"/>
    <origin xyz="0.101 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0071" upper="0.0175" effort="2.0" velocity="6.0"/>
  </joint>
  <link name="l_forearm">
    <inertial><origin xyz="0 0 0"/><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual>
      <origin xyz="0.06 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.014" length="0.12"/></geometry>
      <material name="grey"><color rgba="0.8 0.8 0.85 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.016"/></geometry>
      <material name="blue"><color rgba="0.25 0.3 0.6 1"/></material>
    </visual>
  </link>
  <joint name="l_hand_joint" type="fixed">
    <parent link="l_forearm"/>
    <child link="l_hand"/>
    <origin xyz="0.120 0 0" rpy="0 0 0"/>
  </joint>
  <link name="l_hand">
    <inertial><origin xyz="0 0 0"/><mass value="0.05"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.02 0.03"/></geometry>
      <material name="orange"><color rgba="0.9 0.6 0.2 1"/></material>
    </visual>
  </link>
</robot>
