<?xml version="1.0"?>
<robot name="paper_robot">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="375.0"/>
      <inertia ixx="280.0" ixy="0" ixz="0" iyy="165.0" iyz="0" izz="250.0"/>
    </inertial>
    <visual><geometry><box size="1.2 1.2 1.2"/></geometry></visual>
    <collision><geometry><box size="1.2 1.2 1.2"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <mass value="5.1"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/>
    </inertial>
    <visual><origin xyz="0 0 0.085"/><geometry><cylinder radius="0.1" length="0.17"/></geometry></visual>
    <collision><origin xyz="0 0 0.085"/><geometry><cylinder radius="0.1" length="0.17"/></geometry></collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.6" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.56" upper="12.56" effort="1e6" velocity="1e3"/>
  </joint>
  <transmission name="transmission1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.65" rpy="0 0 0"/>
      <mass value="18.8"/>
      <inertia ixx="1.65" ixy="0" ixz="0" iyy="1.65" iyz="0" izz="0.64"/>
    </inertial>
    <visual><origin xyz="0 0 0.65"/><geometry><cylinder radius="0.08" length="1.3"/></geometry></visual>
    <collision><origin xyz="0 0 0.65"/><geometry><cylinder radius="0.08" length="1.3"/></geometry></collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.17" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-12.56" upper="12.56" effort="1e6" velocity="1e3"/>
  </joint>
  <transmission name="transmission2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor2"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <mass value="8.9"/>
      <inertia ixx="0.15" ixy="0" ixz="0" iyy="0.15" iyz="0" izz="0.03"/>
    </inertial>
    <visual><origin xyz="0 0 0.085"/><geometry><cylinder radius="0.08" length="0.17"/></geometry></visual>
    <collision><origin xyz="0 0 0.085"/><geometry><cylinder radius="0.08" length="0.17"/></geometry></collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.0 0.0 1.3" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.56" upper="12.56" effort="1e6" velocity="1e3"/>
  </joint>
  <transmission name="transmission3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor3"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.65" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.25" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.03"/>
    </inertial>
    <visual><origin xyz="0 0 0.65"/><geometry><cylinder radius="0.06" length="1.3"/></geometry></visual>
    <collision><origin xyz="0 0 0.65"/><geometry><cylinder radius="0.06" length="1.3"/></geometry></collision>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0 0.0 0.17" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-12.56" upper="12.56" effort="1e6" velocity="1e3"/>
  </joint>
  <transmission name="transmission4">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint4"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor4"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <mass value="11.7"/>
      <inertia ixx="0.26" ixy="0" ixz="0" iyy="0.26" iyz="0" izz="0.03"/>
    </inertial>
    <visual><origin xyz="0 0 0.085"/><geometry><cylinder radius="0.06" length="0.17"/></geometry></visual>
    <collision><origin xyz="0 0 0.085"/><geometry><cylinder radius="0.06" length="0.17"/></geometry></collision>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.0 0.0 1.3" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.56" upper="12.56" effort="1e6" velocity="1e3"/>
  </joint>
  <transmission name="transmission5">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint5"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor5"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="5.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/>
    </inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.0 0.0 0.17" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-12.56" upper="12.56" effort="1e6" velocity="1e3"/>
  </joint>
  <transmission name="transmission6">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint6"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor6"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <mass value="4.7"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.02"/>
    </inertial>
    <visual><origin xyz="0 0 0.0"/><geometry><sphere radius="0.05"/></geometry></visual>
    <collision><origin xyz="0 0 0.0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0.0 0.0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.56" upper="12.56" effort="1e6" velocity="1e3"/>
  </joint>
  <transmission name="transmission7">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint7"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor7"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="ee"/>
  <joint name="ee_joint" type="fixed">
    <parent link="link7"/>
    <child link="ee"/>
    <origin xyz="0 0 0.0" rpy="0 0 0"/>
  </joint>
</robot>
