<?xml version="1.0"?>
<!--
  Franka Emika Panda hand (gripper) with two independent prismatic fingers, written for
  drake_teleop. A separate model from the arm, so its model instance's actuation input has
  exactly the 2 finger actuators. drake_teleop.models.add_panda welds panda_hand to the arm
  flange (panda_link8) rotated by -pi/4 about the flange z axis, as Franka mounts it.

  Frames: panda_hand is the hand's mounting frame (z along the approach direction, fingers
  move along +y / -y). panda_hand_tcp is the tool centre point 0.1034 m along z, between
  the finger pads. Each finger joint is 0 when its pad's inner face touches the hand's
  x-z plane, so the opening between the pads is q1 + q2 (0 to 0.08 m).

  Mass and inertia of the hand and fingers: franka_description's values (hand 0.73 kg).
  Finger pads are compliant-hydroelastic boxes with friction 1.0, for pinching a bar.
-->
<robot name="panda_hand" xmlns:drake="http://drake.mit.edu">
  <material name="panda_white">
    <color rgba="0.92 0.92 0.92 1"/>
  </material>
  <material name="panda_finger">
    <color rgba="0.2 0.2 0.22 1"/>
  </material>

  <link name="panda_hand">
    <inertial>
      <origin xyz="-0.01 0 0.03" rpy="0 0 0"/>
      <mass value="0.73"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.0017"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.06 0.2 0.055"/></geometry>
      <material name="panda_white"/>
    </visual>
    <collision name="panda_hand_body">
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.06 0.2 0.055"/></geometry>
    </collision>
  </link>

  <!-- Tool centre point: massless, welded to the hand; the end-effector frame. -->
  <link name="panda_hand_tcp"/>
  <joint name="panda_hand_tcp_joint" type="fixed">
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
    <parent link="panda_hand"/>
    <child link="panda_hand_tcp"/>
  </joint>

  <link name="panda_leftfinger">
    <inertial>
      <origin xyz="0 0.007 0.027" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="3.89e-06" ixy="0" ixz="0" iyy="4.15e-06" iyz="0" izz="7.5e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0.007 0.027" rpy="0 0 0"/>
      <geometry><box size="0.02 0.014 0.054"/></geometry>
      <material name="panda_finger"/>
    </visual>
    <collision name="panda_leftfinger_pad">
      <origin xyz="0 0.007 0.027" rpy="0 0 0"/>
      <geometry><box size="0.02 0.014 0.054"/></geometry>
      <drake:proximity_properties>
        <drake:compliant_hydroelastic/>
        <drake:hydroelastic_modulus value="1e7"/>
        <drake:hunt_crossley_dissipation value="5"/>
        <drake:mu_dynamic value="1.0"/>
        <drake:mu_static value="1.0"/>
      </drake:proximity_properties>
    </collision>
  </link>

  <link name="panda_rightfinger">
    <inertial>
      <origin xyz="0 -0.007 0.027" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="3.89e-06" ixy="0" ixz="0" iyy="4.15e-06" iyz="0" izz="7.5e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.007 0.027" rpy="0 0 0"/>
      <geometry><box size="0.02 0.014 0.054"/></geometry>
      <material name="panda_finger"/>
    </visual>
    <collision name="panda_rightfinger_pad">
      <origin xyz="0 -0.007 0.027" rpy="0 0 0"/>
      <geometry><box size="0.02 0.014 0.054"/></geometry>
      <drake:proximity_properties>
        <drake:compliant_hydroelastic/>
        <drake:hydroelastic_modulus value="1e7"/>
        <drake:hunt_crossley_dissipation value="5"/>
        <drake:mu_dynamic value="1.0"/>
        <drake:mu_static value="1.0"/>
      </drake:proximity_properties>
    </collision>
  </link>

  <joint name="panda_finger_joint1" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <parent link="panda_hand"/>
    <child link="panda_leftfinger"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="70" velocity="0.2"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <parent link="panda_hand"/>
    <child link="panda_rightfinger"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" effort="70" velocity="0.2"/>
  </joint>

  <transmission name="panda_finger_transmission1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_finger_joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="panda_finger_motor1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="panda_finger_transmission2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_finger_joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="panda_finger_motor2"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>

  <!-- Closed fingers touch pad to pad; the joint limit, not contact, stops them. -->
  <drake:collision_filter_group name="panda_fingers">
    <drake:member link="panda_leftfinger"/>
    <drake:member link="panda_rightfinger"/>
    <drake:ignored_collision_filter_group name="panda_fingers"/>
  </drake:collision_filter_group>
</robot>
