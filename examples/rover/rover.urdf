<?xml version="1.0" encoding="utf-8"?>
<!-- rover: a differential-drive base carrying a UR5 arm, primitives only (no meshes).

The base: a box chassis (0.6 x 0.36 x 0.25 m, 40 kg, 0.06 m above the floor), two driven wheels (radius 0.1 m,
2 kg) on the axis under the chassis' centre, 0.48 m apart, and four passive casters (balls of 0.04 m, their
swivels left out: fixed). It faces +x: positive wheel rates drive it forward (both wheel axes +y).
The arm: UR5 as example-robot-data's ur5_robot.urdf gives it (its joint origins, axes, limits, efforts and
inertial parameters, copied), its links drawn as cylinders along the real link lengths, mounted on the
chassis top at (0.1, -0.08) m. After the flange (UR5's ee_fixed_joint, 0.0823 m along wrist_3's y axis) a
force/torque sensor disc (0.3 kg) and a tool rod (0.2 kg, 0.1 m), their z axis along the flange's.
-->
<robot name="rover">
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="black"><color rgba="0.1 0.1 0.1 1"/></material>
  <material name="blue"><color rgba="0.2 0.35 0.7 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.185" rpy="0 0 0"/>
      <mass value="40.0"/>
      <inertia ixx="0.6403333333333333" ixy="0" ixz="0" iyy="1.4083333333333332" iyz="0" izz="1.632"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.185" rpy="0 0 0"/>
      <geometry><box size="0.6 0.36 0.25"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.185" rpy="0 0 0"/>
      <geometry><box size="0.6 0.36 0.25"/></geometry>
    </collision>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0 -0.24 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="20.0" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wheel_right_link">
    <inertial>
      <origin xyz="0 0 0" rpy="1.57079632679 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.005266666666666667" ixy="0" ixz="0" iyy="0.005266666666666667" iyz="0" izz="0.010000000000000002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.57079632679 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.57079632679 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0 0.24 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="20.0" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wheel_left_link">
    <inertial>
      <origin xyz="0 0 0" rpy="1.57079632679 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.005266666666666667" ixy="0" ixz="0" iyy="0.005266666666666667" iyz="0" izz="0.010000000000000002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.57079632679 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.57079632679 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="caster_front_right_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_front_right_link"/>
    <origin xyz="0.24 -0.13 0.04" rpy="0 0 0"/>
  </joint>
  <link name="caster_front_right_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.000192" ixy="0" ixz="0" iyy="0.000192" iyz="0" izz="0.000192"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <joint name="caster_front_left_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_front_left_link"/>
    <origin xyz="0.24 0.13 0.04" rpy="0 0 0"/>
  </joint>
  <link name="caster_front_left_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.000192" ixy="0" ixz="0" iyy="0.000192" iyz="0" izz="0.000192"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <joint name="caster_back_right_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_back_right_link"/>
    <origin xyz="-0.24 -0.13 0.04" rpy="0 0 0"/>
  </joint>
  <link name="caster_back_right_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.000192" ixy="0" ixz="0" iyy="0.000192" iyz="0" izz="0.000192"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <joint name="caster_back_left_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_back_left_link"/>
    <origin xyz="-0.24 0.13 0.04" rpy="0 0 0"/>
  </joint>
  <link name="caster_back_left_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.000192" ixy="0" ixz="0" iyy="0.000192" iyz="0" izz="0.000192"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <joint name="arm_mount_joint" type="fixed">
    <parent link="base_link"/>
    <child link="arm_base_link"/>
    <origin xyz="0.1 -0.08 0.31" rpy="0 0 0"/>
  </joint>
  <link name="arm_base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00443333156" ixy="0" ixz="0" iyy="0.00443333156" iyz="0" izz="0.0072"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.05"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.05"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="arm_base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0.0 0.0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="150.0" velocity="3.15" lower="-6.28318530718" upper="6.28318530718"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.010267495893" ixy="0" ixz="0" iyy="0.010267495893" iyz="0" izz="0.00666"/>
    </inertial>
    <visual>
      <origin xyz="0 0.06 0" rpy="1.57079632679 0 0"/>
      <geometry><cylinder radius="0.06" length="0.135"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0.06 0" rpy="1.57079632679 0 0"/>
      <geometry><cylinder radius="0.06" length="0.135"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0.0 0.13585 0.0" rpy="0 1.57079632679 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="150.0" velocity="3.15" lower="-6.28318530718" upper="6.28318530718"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <mass value="8.393"/>
      <inertia ixx="0.22689067591" ixy="0" ixz="0" iyy="0.22689067591" iyz="0" izz="0.0151074"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.2125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.054" length="0.425"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.2125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.054" length="0.425"/></geometry>
    </collision>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0.0 -0.1197 0.425" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="150.0" velocity="3.15" lower="-3.14159265359" upper="3.14159265359"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="2.275"/>
      <inertia ixx="0.049443313556" ixy="0" ixz="0" iyy="0.049443313556" iyz="0" izz="0.004095"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.196125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.39225"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.196125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.39225"/></geometry>
    </collision>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0.0 0.0 0.39225" rpy="0 1.57079632679 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="28.0" velocity="3.15" lower="-6.28318530718" upper="6.28318530718"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.111172755531" ixy="0" ixz="0" iyy="0.111172755531" iyz="0" izz="0.21942"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0465 0" rpy="1.57079632679 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.093"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0.0465 0" rpy="1.57079632679 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.093"/></geometry>
    </collision>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0.0 0.093 0.0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="28.0" velocity="3.15" lower="-6.28318530718" upper="6.28318530718"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.111172755531" ixy="0" ixz="0" iyy="0.111172755531" iyz="0" izz="0.21942"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.047325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.09465"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.047325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.09465"/></geometry>
    </collision>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0.0 0.0 0.09465" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="28.0" velocity="3.15" lower="-6.28318530718" upper="6.28318530718"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1879"/>
      <inertia ixx="0.0171364731454" ixy="0" ixz="0" iyy="0.0171364731454" iyz="0" izz="0.033822"/>
    </inertial>
    <visual>
      <origin xyz="0 0.04115 0" rpy="1.57079632679 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.0823"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0.04115 0" rpy="1.57079632679 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.0823"/></geometry>
    </collision>
  </link>
  <joint name="ft_sensor_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="ft_sensor_link"/>
    <origin xyz="0 0.0823 0" rpy="-1.57079632679 0 0"/>
  </joint>
  <link name="ft_sensor_link">
    <inertial>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00014249999999999997" ixy="0" ixz="0" iyy="0.00014249999999999997" iyz="0" izz="0.00024"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="ft_sensor_link"/>
    <child link="tool_link"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/>
  </joint>
  <link name="tool_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.00017791666666666672" ixy="0" ixz="0" iyy="0.00017791666666666672" iyz="0" izz="2.2499999999999998e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.1"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.1"/></geometry>
    </collision>
  </link>
</robot>
