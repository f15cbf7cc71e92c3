<?xml version="1.0"?>
<robot name="three_link_robot">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="40.0"/>
      <inertia ixx="3.0" ixy="0" ixz="0" iyy="2.2" iyz="0" izz="2.6"/>
    </inertial>
    <visual><geometry><box size="0.5 0.4 0.4"/></geometry></visual>
    <collision><geometry><box size="0.5 0.4 0.4"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.018" iyz="0" izz="0.004"/>
    </inertial>
    <visual><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.04" length="0.3"/></geometry></visual>
    <collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.04" length="0.3"/></geometry></collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.1 -0.05 0.2" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-12.56" upper="12.56" effort="1e6" velocity="1e3"/>
  </joint>
  <transmission name="transmission1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.225" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.028" iyz="0" izz="0.002"/>
    </inertial>
    <visual><origin xyz="0 0 0.225"/><geometry><cylinder radius="0.035" length="0.45"/></geometry></visual>
    <collision><origin xyz="0 0 0.225"/><geometry><cylinder radius="0.035" length="0.45"/></geometry></collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.05 0.0 0.3" rpy="0 0 0"/>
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
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.006" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.001"/>
    </inertial>
    <visual><origin xyz="0 0 0.125"/><geometry><cylinder radius="0.03" length="0.25"/></geometry></visual>
    <collision><origin xyz="0 0 0.125"/><geometry><cylinder radius="0.03" length="0.25"/></geometry></collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.0 -0.04 0.45" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.56" upper="12.56" effort="1e6" velocity="1e3"/>
  </joint>
  <transmission name="transmission3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor3"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <link name="ee"/>
  <joint name="ee_joint" type="fixed">
    <parent link="link3"/>
    <child link="ee"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
  </joint>
</robot>
