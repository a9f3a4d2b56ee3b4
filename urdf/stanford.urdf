<?xml version='1.0' encoding='utf-8'?>
<robot name="stanford">
  <link name="base_link">
    <visual name="base_marker">
      <geometry>
        <cylinder radius="0.08353350000000001" length="0.0278445"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="base">
        <color rgba="0.35 0.35 0.38 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 -0.1105 0.39449999999999996" rpy="0.0 -0.0 0.0"/>
      <mass value="9.29"/>
      <inertia ixx="0.276" ixy="0.0" ixz="0.0" iyy="0.071" iyz="-1.1266750552155649e-17" izz="0.255"/>
    </inertial>
    <visual name="link1_axis">
      <geometry>
        <cylinder radius="0.044551200000000006" length="0.1392225"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link1_color">
        <color rgba="0.122 0.467 0.706 1.0"/>
      </material>
    </visual>
    <visual name="link1_offset1">
      <geometry>
        <cylinder radius="0.022275600000000003" length="0.412"/>
      </geometry>
      <origin xyz="0.0 0.0 0.206" rpy="-0.0 -0.0 -1.5707963267948966"/>
      <material name="link1_color">
        <color rgba="0.122 0.467 0.706 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.0 -6.453888631506552e-17 -0.9" rpy="0.0 -0.0 0.0"/>
      <mass value="5.01"/>
      <inertia ixx="0.108" ixy="0.0" ixz="0.0" iyy="0.1" iyz="-5.0210518765041486e-18" izz="0.018"/>
    </inertial>
    <visual name="link2_axis">
      <geometry>
        <cylinder radius="0.044551200000000006" length="0.1392225"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link2_color">
        <color rgba="1.0 0.498 0.055 1.0"/>
      </material>
    </visual>
    <visual name="link2_offset1">
      <geometry>
        <cylinder radius="0.022275600000000003" length="0.154"/>
      </geometry>
      <origin xyz="0.0 0.0 0.077" rpy="-0.0 -0.0 -1.5707963267948966"/>
      <material name="link2_color">
        <color rgba="1.0 0.498 0.055 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="1.2430165011345635e-18 -0.0203 -6.447" rpy="0.0 -0.0 0.0"/>
      <mass value="4.25"/>
      <inertia ixx="2.51" ixy="-2.7668139011011927e-33" ixz="0.0" iyy="2.51" iyz="0.0" izz="0.006"/>
    </inertial>
    <visual name="link3_axis">
      <geometry>
        <cylinder radius="0.044551200000000006" length="0.1392225"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link3_color">
        <color rgba="0.173 0.627 0.173 1.0"/>
      </material>
    </visual>
    <visual name="link3_offset2">
      <geometry>
        <cylinder radius="0.022275600000000003" length="0.0203"/>
      </geometry>
      <origin xyz="6.215082505672817e-19 -0.01015 0.0" rpy="1.5707963267948966 1.5707963267948966 0.0"/>
      <material name="link3_color">
        <color rgba="0.173 0.627 0.173 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link4">
    <inertial>
      <origin xyz="0.0 -0.05399999999999999 -0.092" rpy="0.0 -0.0 0.0"/>
      <mass value="1.08"/>
      <inertia ixx="0.002" ixy="0.0" ixz="0.0" iyy="0.001" iyz="2.2262192697976998e-36" izz="0.001"/>
    </inertial>
    <visual name="link4_axis">
      <geometry>
        <cylinder radius="0.044551200000000006" length="0.1392225"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link4_color">
        <color rgba="0.839 0.153 0.157 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link5">
    <inertial>
      <origin xyz="0.0 -0.0029999999999999654 0.566" rpy="0.0 -0.0 0.0"/>
      <mass value="0.63"/>
      <inertia ixx="0.0021333333333333334" ixy="0.0" ixz="0.0" iyy="0.0008666666666666666" iyz="2.4492935982947065e-20" izz="0.0012666666666666666"/>
    </inertial>
    <visual name="link5_axis">
      <geometry>
        <cylinder radius="0.044551200000000006" length="0.1392225"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="link5_color">
        <color rgba="0.58 0.404 0.741 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link6">
    <inertial>
      <origin xyz="0.0 0.0 1.554" rpy="0.0 -0.0 0.0"/>
      <mass value="0.51"/>
      <inertia ixx="0.013" ixy="0.0" ixz="0.0" iyy="0.013" iyz="0.0" izz="0.0003"/>
    </inertial>
    <visual name="link6_axis">
      <geometry>
        <cylinder radius="0.044551200000000006" length="0.1392225"/>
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
    <limit effort="100.0" velocity="10.0" lower="-2.9670597283903604" upper="2.9670597283903604"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.412" rpy="-1.5707963267948966 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-2.9670597283903604" upper="2.9670597283903604"/>
  </joint>
  <joint name="joint3" type="prismatic">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.0 0.0 0.154" rpy="1.5707963267948966 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="0.3048" upper="1.27"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="1.2430165011345635e-18 -0.0203 0.0" rpy="0.0 -0.0 -1.5707963267948966"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-2.9670597283903604" upper="2.9670597283903604"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-1.5707963267948966" upper="1.5707963267948966"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-2.9670597283903604" upper="2.9670597283903604"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link6"/>
    <child link="tip"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
</robot>
