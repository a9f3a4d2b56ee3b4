<?xml version='1.0' encoding='utf-8'?>
<robot name="scara">
  <link name="base_link">
    <visual name="base_marker">
      <geometry>
        <cylinder radius="0.053864999999999996" length="0.017955"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="base">
        <color rgba="0.35 0.35 0.38 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.1625 0.0 0.387" rpy="0.0 -0.0 0.0"/>
      <mass value="6.0"/>
      <inertia ixx="0.0048" ixy="0.0" ixz="0.0" iyy="0.0528125" iyz="0.0" izz="0.0528125"/>
    </inertial>
    <visual name="link1_axis">
      <geometry>
        <cylinder radius="0.028728" length="0.089775"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link1_color">
        <color rgba="0.122 0.467 0.706 1.0"/>
      </material>
    </visual>
    <visual name="link1_offset1">
      <geometry>
        <cylinder radius="0.014364" length="0.387"/>
      </geometry>
      <origin xyz="0.0 0.0 0.1935" rpy="-0.0 -0.0 -1.5707963267948966"/>
      <material name="link1_color">
        <color rgba="0.122 0.467 0.706 1.0"/>
      </material>
    </visual>
    <visual name="link1_offset2">
      <geometry>
        <cylinder radius="0.014364" length="0.325"/>
      </geometry>
      <origin xyz="0.1625 0.0 0.387" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="link1_color">
        <color rgba="0.122 0.467 0.706 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.1375 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0032" ixy="0.0" ixz="0.0" iyy="0.025208333333333333" iyz="3.4284068586442713e-35" izz="0.025208333333333333"/>
    </inertial>
    <visual name="link2_axis">
      <geometry>
        <cylinder radius="0.028728" length="0.089775"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link2_color">
        <color rgba="1.0 0.498 0.055 1.0"/>
      </material>
    </visual>
    <visual name="link2_offset2">
      <geometry>
        <cylinder radius="0.014364" length="0.275"/>
      </geometry>
      <origin xyz="0.1375 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="link2_color">
        <color rgba="1.0 0.498 0.055 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.0 0.0 0.105" rpy="0.0 -0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.003675" ixy="0.0" ixz="0.0" iyy="0.003675" iyz="0.0" izz="5e-05"/>
    </inertial>
    <visual name="link3_axis">
      <geometry>
        <cylinder radius="0.028728" length="0.089775"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link3_color">
        <color rgba="0.173 0.627 0.173 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link4">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0002" ixy="0.0" ixz="0.0" iyy="0.0002" iyz="0.0" izz="0.0004"/>
    </inertial>
    <visual name="link4_axis">
      <geometry>
        <cylinder radius="0.028728" length="0.089775"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link4_color">
        <color rgba="0.839 0.153 0.157 1.0"/>
      </material>
    </visual>
  </link>
  <link name="tip"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-0.8726646259971648" upper="0.8726646259971648"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.325 0.0 0.387" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-1.53588974175501" upper="1.53588974175501"/>
  </joint>
  <joint name="joint3" type="prismatic">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.275 0.0 0.0" rpy="3.141592653589793 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="0.0" upper="0.21"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link4"/>
    <child link="tip"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
</robot>
