<?xml version='1.0' encoding='utf-8'?>
<robot name="rp_arm">
  <link name="base_link">
    <visual name="base_marker">
      <geometry>
        <cylinder radius="0.045" length="0.015"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="base">
        <color rgba="0.35 0.35 0.38 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.15 -9.184850993605149e-18 9.184850993605149e-18" rpy="0.0 -0.0 0.0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0009" ixy="8.633759933988839e-19" ixz="-8.633759933988839e-19" iyy="0.015" iyz="5.286653233883047e-35" izz="0.015"/>
    </inertial>
    <visual name="link1_axis">
      <geometry>
        <cylinder radius="0.024" length="0.075"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link1_color">
        <color rgba="0.122 0.467 0.706 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.0 0.0 -0.25" rpy="0.0 -0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.020833333333333332" ixy="0.0" ixz="0.0" iyy="0.020833333333333332" iyz="0.0" izz="0.0002"/>
    </inertial>
    <visual name="link2_axis">
      <geometry>
        <cylinder radius="0.024" length="0.075"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link2_color">
        <color rgba="1.0 0.498 0.055 1.0"/>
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
  <joint name="joint2" type="prismatic">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 -0.0 1.5707963267948966"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="0.3" upper="1.0"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
</robot>
