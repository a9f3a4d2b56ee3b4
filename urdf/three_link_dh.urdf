<?xml version='1.0' encoding='utf-8'?>
<robot name="three_link_dh">
  <link name="base_link">
    <visual name="base_marker">
      <geometry>
        <cylinder radius="0.10349999999999998" length="0.034499999999999996"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="base">
        <color rgba="0.35 0.35 0.38 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="3.0"/>
      <inertia ixx="0.25" ixy="0.0" ixz="0.0" iyy="0.25" iyz="0.0" izz="0.25"/>
    </inertial>
    <visual name="link1_axis">
      <geometry>
        <cylinder radius="0.0552" length="0.1725"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link1_color">
        <color rgba="0.122 0.467 0.706 1.0"/>
      </material>
    </visual>
    <visual name="link1_offset2">
      <geometry>
        <cylinder radius="0.0276" length="1.0"/>
      </geometry>
      <origin xyz="0.5 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="link1_color">
        <color rgba="0.122 0.467 0.706 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.4 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="2.0"/>
      <inertia ixx="0.11" ixy="0.0" ixz="0.0" iyy="0.11" iyz="0.0" izz="0.11"/>
    </inertial>
    <visual name="link2_axis">
      <geometry>
        <cylinder radius="0.0552" length="0.1725"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link2_color">
        <color rgba="1.0 0.498 0.055 1.0"/>
      </material>
    </visual>
    <visual name="link2_offset2">
      <geometry>
        <cylinder radius="0.0276" length="0.8"/>
      </geometry>
      <origin xyz="0.4 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="link2_color">
        <color rgba="1.0 0.498 0.055 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.25 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.021" ixy="0.0" ixz="0.0" iyy="0.021" iyz="0.0" izz="0.021"/>
    </inertial>
    <visual name="link3_axis">
      <geometry>
        <cylinder radius="0.0552" length="0.1725"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link3_color">
        <color rgba="0.173 0.627 0.173 1.0"/>
      </material>
    </visual>
    <visual name="link3_offset2">
      <geometry>
        <cylinder radius="0.0276" length="0.5"/>
      </geometry>
      <origin xyz="0.25 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="link3_color">
        <color rgba="0.173 0.627 0.173 1.0"/>
      </material>
    </visual>
  </link>
  <link name="tip"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.8 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link3"/>
    <child link="tip"/>
    <origin xyz="0.5 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
</robot>
