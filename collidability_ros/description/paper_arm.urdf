<?xml version="1.0"?>
<!-- The four-link spatial arm of Choi and Kim, Section 4: links 1 m long, 10 kg, 5/6 kg m^2 about
     the axes across the link (a slender rod, m l^2 / 12). Joint axes alternate yaw (z) and
     pitch (y); at q = 0 the arm lies stretched along the base x axis. Each link frame sits at
     its joint and the link runs along its local +x axis to the next joint. -->
<robot name="paper_arm">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" velocity="3.0" effort="300.0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.833333333333" iyz="0" izz="0.833333333333"/>
    </inertial>
    <collision>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.05" length="1.0"/></geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" velocity="3.0" effort="300.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.833333333333" iyz="0" izz="0.833333333333"/>
    </inertial>
    <collision>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.05" length="1.0"/></geometry>
    </collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" velocity="3.0" effort="300.0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.833333333333" iyz="0" izz="0.833333333333"/>
    </inertial>
    <collision>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.05" length="1.0"/></geometry>
    </collision>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" velocity="3.0" effort="300.0"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.833333333333" iyz="0" izz="0.833333333333"/>
    </inertial>
    <collision>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.05" length="1.0"/></geometry>
    </collision>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="link4"/>
    <child link="ee"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee"/>
</robot>
