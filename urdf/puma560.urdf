<?xml version='1.0' encoding='utf-8'?>
<robot name="puma560">
  <link name="base_link">
    <visual name="base_marker">
      <geometry>
        <cylinder radius="0.07676775" length="0.02558925"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="base">
        <color rgba="0.35 0.35 0.38 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 0.0 0.672" rpy="0.0 -0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.175" ixy="0.0" ixz="0.0" iyy="0.175" iyz="1.071565949253934e-17" izz="0.35"/>
    </inertial>
    <visual name="link1_axis">
      <geometry>
        <cylinder radius="0.0409428" length="0.12794625"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link1_color">
        <color rgba="0.122 0.467 0.706 1.0"/>
      </material>
    </visual>
    <visual name="link1_offset1">
      <geometry>
        <cylinder radius="0.0204714" length="0.672"/>
      </geometry>
      <origin xyz="0.0 0.0 0.336" rpy="-0.0 -0.0 -1.5707963267948966"/>
      <material name="link1_color">
        <color rgba="0.122 0.467 0.706 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.068 0.006 0.2275" rpy="0.0 -0.0 0.0"/>
      <mass value="17.4"/>
      <inertia ixx="0.13" ixy="0.0" ixz="0.0" iyy="0.524" iyz="0.0" izz="0.539"/>
    </inertial>
    <visual name="link2_axis">
      <geometry>
        <cylinder radius="0.0409428" length="0.12794625"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link2_color">
        <color rgba="1.0 0.498 0.055 1.0"/>
      </material>
    </visual>
    <visual name="link2_offset2">
      <geometry>
        <cylinder radius="0.0204714" length="0.4318"/>
      </geometry>
      <origin xyz="0.2159 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="link2_color">
        <color rgba="1.0 0.498 0.055 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.0 0.07 0.16415" rpy="0.0 -0.0 0.0"/>
      <mass value="4.8"/>
      <inertia ixx="0.0685" ixy="0.0" ixz="0.0" iyy="0.015" iyz="-4.194415287079685e-18" izz="0.0835"/>
    </inertial>
    <visual name="link3_axis">
      <geometry>
        <cylinder radius="0.0409428" length="0.12794625"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link3_color">
        <color rgba="0.173 0.627 0.173 1.0"/>
      </material>
    </visual>
    <visual name="link3_offset1">
      <geometry>
        <cylinder radius="0.0204714" length="0.15005"/>
      </geometry>
      <origin xyz="0.0 0.0 0.075025" rpy="-0.0 -0.0 -1.5707963267948966"/>
      <material name="link3_color">
        <color rgba="0.173 0.627 0.173 1.0"/>
      </material>
    </visual>
    <visual name="link3_offset2">
      <geometry>
        <cylinder radius="0.0204714" length="0.0203"/>
      </geometry>
      <origin xyz="0.01015 0.0 0.15005" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="link3_color">
        <color rgba="0.173 0.627 0.173 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link4">
    <inertial>
      <origin xyz="0.0 1.1634144591899855e-18 0.45080000000000003" rpy="0.0 -0.0 0.0"/>
      <mass value="0.82"/>
      <inertia ixx="0.0018" ixy="0.0" ixz="0.0" iyy="0.0018" iyz="-3.061616997868383e-20" izz="0.0013"/>
    </inertial>
    <visual name="link4_axis">
      <geometry>
        <cylinder radius="0.0409428" length="0.12794625"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link4_color">
        <color rgba="0.839 0.153 0.157 1.0"/>
      </material>
    </visual>
    <visual name="link4_offset1">
      <geometry>
        <cylinder radius="0.0204714" length="0.4318"/>
      </geometry>
      <origin xyz="0.0 0.0 0.2159" rpy="-0.0 -0.0 -1.5707963267948966"/>
      <material name="link4_color">
        <color rgba="0.839 0.153 0.157 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link5">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.34"/>
      <inertia ixx="0.0003" ixy="0.0" ixz="0.0" iyy="0.0003" iyz="-6.123233995736769e-21" izz="0.0004"/>
    </inertial>
    <visual name="link5_axis">
      <geometry>
        <cylinder radius="0.0409428" length="0.12794625"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link5_color">
        <color rgba="0.58 0.404 0.741 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link6">
    <inertial>
      <origin xyz="0.0 0.0 0.032" rpy="0.0 -0.0 0.0"/>
      <mass value="0.09"/>
      <inertia ixx="0.00015" ixy="0.0" ixz="0.0" iyy="0.00015" iyz="0.0" izz="4e-05"/>
    </inertial>
    <visual name="link6_axis">
      <geometry>
        <cylinder radius="0.0409428" length="0.12794625"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link6_color">
        <color rgba="0.09 0.745 0.812 1.0"/>
      </material>
    </visual>
  </link>
  <link name="tip"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-2.792526803190927" upper="2.792526803190927"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.672" rpy="1.5707963267948966 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-0.7853981633974483" upper="3.9269908169872414"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4318 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-3.9269908169872414" upper="0.7853981633974483"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0203 0.0 0.15005" rpy="-1.5707963267948966 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-1.9198621771937625" upper="2.9670597283903604"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.0 0.0 0.4318" rpy="1.5707963267948966 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-1.7453292519943295" upper="1.7453292519943295"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-4.642575810304916" upper="4.642575810304916"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link6"/>
    <child link="tip"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
</robot>
