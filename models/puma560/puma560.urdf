<?xml version="1.0"?>
<!-- PUMA 560 from the standard DH table of toolbox.yaml (next to this file, with the
     sources; tests/test_models.py checks this file against it).
     Each URDF link frame L_i is DH frame i-1 moved by Tz(d_i) and turned by Rz(q_i);
     DH frame i = L_i Tx(a_i) Rx(alpha_i). So the origin of joint i+1 in L_i is
     Tx(a_i) Rx(alpha_i) Tz(d_i+1), and centres of mass and inertias given in DH frame i
     are moved into L_i by Tx(a_i) Rx(alpha_i). The world frame is the DH base frame at
     the foot of the pedestal. Motor inertia Jm and gear ratio G sit on each actuator,
     so the joint-space inertia includes Jm G^2; viscous friction is joint damping B G^2. -->
<robot name="puma560" xmlns:drake="http://drake.mit.edu">
  <material name="base_grey"><color rgba="0.7 0.7 0.72 1"/></material>
  <material name="arm_grey"><color rgba="0.86 0.86 0.88 1"/></material>
  <material name="marker_black"><color rgba="0.02 0.02 0.02 1"/></material>
  <link name="base">
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.25" length="0.02"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1e-06"/>
      <inertia ixx="0.175" iyy="0.175" izz="0.35" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.335915" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.67183"/></geometry>
      <material name="base_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.07475" length="0.26"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.67183" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.79252680319093" upper="2.79252680319093" velocity="10"/>
    <dynamics damping="5.8018217679508"/>
  </joint>
  <transmission name="transmission1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor1">
      <drake:rotor_inertia value="0.0002"/>
      <drake:gear_ratio value="-62.6111"/>
    </actuator>
  </transmission>
  <link name="link2">
    <inertial>
      <origin xyz="0.068 0.006 0.2275"/>
      <mass value="17.4"/>
      <inertia ixx="0.13" iyy="0.524" izz="0.539" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.2159 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.065" length="0.4318"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <visual>
      <origin xyz="0.4318 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0575" length="0.16"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.785398163397448" upper="3.92699081698724" velocity="10"/>
    <dynamics damping="9.496868641825"/>
  </joint>
  <transmission name="transmission2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor2">
      <drake:rotor_inertia value="0.0002"/>
      <drake:gear_ratio value="107.815"/>
    </actuator>
  </transmission>
  <link name="link3">
    <inertial>
      <origin xyz="0 0.07 0.0141"/>
      <mass value="4.8"/>
      <inertia ixx="0.066" iyy="0.02" izz="0.086" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.075025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.15005"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <visual>
      <origin xyz="0.01015 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.05" length="0.0203"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <visual>
      <origin xyz="0.0203 0 0" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.04" length="0.12"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4318 0 0.15005" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.92699081698724" upper="0.785398163397448" velocity="10"/>
    <dynamics damping="3.9804259903722"/>
  </joint>
  <transmission name="transmission3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor3">
      <drake:rotor_inertia value="0.0002"/>
      <drake:gear_ratio value="-53.7063"/>
    </actuator>
  </transmission>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.019"/>
      <mass value="0.82"/>
      <inertia ixx="0.0018" iyy="0.0018" izz="0.0013" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2159" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.4318"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.035" length="0.1"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0203 0.4318 0" rpy="-1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.91986217719376" upper="2.96705972839036" velocity="10"/>
    <dynamics damping="0.411645229697152"/>
  </joint>
  <transmission name="transmission4">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint4"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor4">
      <drake:rotor_inertia value="3.3e-05"/>
      <drake:gear_ratio value="76.0364"/>
    </actuator>
  </transmission>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.34"/>
      <inertia ixx="0.0003" iyy="0.0003" izz="0.0004" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.74532925199433" upper="1.74532925199433" velocity="10"/>
    <dynamics damping="0.4272830209354"/>
  </joint>
  <transmission name="transmission5">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint5"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor5">
      <drake:rotor_inertia value="3.3e-05"/>
      <drake:gear_ratio value="71.923"/>
    </actuator>
  </transmission>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.032"/>
      <mass value="0.09"/>
      <inertia ixx="0.00015" iyy="0.00015" izz="4e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.03"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.081" rpy="0 0 0"/>
      <geometry><cylinder radius="0.008" length="0.102"/></geometry>
      <material name="arm_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.15"/>
      <geometry><sphere radius="0.01"/></geometry>
      <material name="marker_black"/>
    </visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="-1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.64257581030492" upper="4.64257581030492" velocity="10"/>
    <dynamics damping="0.2158232532732"/>
  </joint>
  <transmission name="transmission6">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint6"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor6">
      <drake:rotor_inertia value="3.3e-05"/>
      <drake:gear_ratio value="76.686"/>
    </actuator>
  </transmission>
  <!-- flange: DH frame 6 (d6 = 0, so at the wrist centre) -->
  <frame name="flange" link="link6" xyz="0 0 0"/>
  <!-- tool centre: 0.15 m along the flange z axis, the centre of the marker ball -->
  <frame name="tool" link="link6" xyz="0 0 0.15"/>
</robot>
