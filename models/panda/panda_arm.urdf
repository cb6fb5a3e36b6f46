<?xml version="1.0"?>
<!--
  Franka Emika Panda arm (links panda_link0..panda_link8), written for drake_teleop.

  Kinematics: Franka's modified Denavit-Hartenberg table (joint origins as in
  franka_description). Limits: Franka's published joint position, velocity and torque
  limits. Inertial parameters: the identified values of Gaz et al., "Dynamic
  Identification of the Franka Emika Panda Robot With Retrieval of Feasible Parameters
  Using Penalty-Based Optimization", RA-L 2019 (as published in franka_description),
  expressed in each link frame with the centre of mass at <origin> and the rotational
  inertia about the centre of mass. panda_link0 is welded to the world, so its inertia never
  enters the dynamics; it carries a plausible (not identified) value.

  Collision and visual geometry are primitives (capsules, cylinders) sized to enclose each
  link; see models/README.md. The hand is a separate model (panda_hand.urdf) so that this
  model instance's actuation input has exactly the 7 arm joints.
-->
<robot name="panda" xmlns:drake="http://drake.mit.edu">
  <material name="panda_white">
    <color rgba="0.92 0.92 0.92 1"/>
  </material>
  <material name="panda_grey">
    <color rgba="0.25 0.25 0.28 1"/>
  </material>

  <link name="panda_link0">
    <inertial>
      <origin xyz="-0.025 0 0.057" rpy="0 0 0"/>
      <mass value="2.8"/>
      <inertia ixx="0.0075" ixy="0" ixz="0" iyy="0.0106" iyz="0" izz="0.0099"/>
    </inertial>
    <visual>
      <origin xyz="-0.02 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.14"/></geometry>
      <material name="panda_white"/>
    </visual>
    <collision name="panda_link0_body">
      <origin xyz="-0.02 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.14"/></geometry>
    </collision>
  </link>

  <link name="panda_link1">
    <inertial>
      <origin xyz="3.875e-03 2.081e-03 -0.1750" rpy="0 0 0"/>
      <mass value="4.970684"/>
      <inertia ixx="7.0337e-01" ixy="-1.3900e-04" ixz="6.7720e-03"
               iyy="7.0661e-01" iyz="1.9169e-02" izz="9.1170e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <geometry><drake:capsule radius="0.06" length="0.16"/></geometry>
      <material name="panda_white"/>
    </visual>
    <collision name="panda_link1_body">
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <geometry><drake:capsule radius="0.06" length="0.16"/></geometry>
    </collision>
  </link>

  <link name="panda_link2">
    <inertial>
      <origin xyz="-3.141e-03 -2.872e-02 3.495e-03" rpy="0 0 0"/>
      <mass value="0.646926"/>
      <inertia ixx="7.9620e-03" ixy="-3.9250e-03" ixz="1.0254e-02"
               iyy="2.8110e-02" iyz="7.0400e-04" izz="2.5995e-02"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.10 0" rpy="1.5707963267948966 0 0"/>
      <geometry><drake:capsule radius="0.06" length="0.12"/></geometry>
      <material name="panda_white"/>
    </visual>
    <collision name="panda_link2_body">
      <origin xyz="0 -0.10 0" rpy="1.5707963267948966 0 0"/>
      <geometry><drake:capsule radius="0.06" length="0.12"/></geometry>
    </collision>
  </link>

  <link name="panda_link3">
    <inertial>
      <origin xyz="2.7518e-02 3.9252e-02 -6.6502e-02" rpy="0 0 0"/>
      <mass value="3.228604"/>
      <inertia ixx="3.7242e-02" ixy="-4.7610e-03" ixz="-1.1396e-02"
               iyy="3.6155e-02" iyz="-1.2805e-02" izz="1.0830e-02"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <geometry><drake:capsule radius="0.06" length="0.08"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
      <material name="panda_grey"/>
    </visual>
    <collision name="panda_link3_body">
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <geometry><drake:capsule radius="0.06" length="0.08"/></geometry>
    </collision>
    <collision name="panda_link3_elbow">
      <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
    </collision>
  </link>

  <link name="panda_link4">
    <inertial>
      <origin xyz="-5.317e-02 1.04419e-01 2.7454e-02" rpy="0 0 0"/>
      <mass value="3.587895"/>
      <inertia ixx="2.5853e-02" ixy="7.7960e-03" ixz="-1.3320e-03"
               iyy="1.9552e-02" iyz="8.6410e-03" izz="2.8323e-02"/>
    </inertial>
    <!-- From the elbow axis to the foot of the forearm: (0,0,0) to (-0.0825, 0.10, 0). -->
    <visual>
      <origin xyz="-0.04125 0.05 0" rpy="-1.5707963267948966 0 0.6896"/>
      <geometry><drake:capsule radius="0.055" length="0.1296"/></geometry>
      <material name="panda_white"/>
    </visual>
    <collision name="panda_link4_body">
      <origin xyz="-0.04125 0.05 0" rpy="-1.5707963267948966 0 0.6896"/>
      <geometry><drake:capsule radius="0.055" length="0.1296"/></geometry>
    </collision>
  </link>

  <link name="panda_link5">
    <inertial>
      <origin xyz="-1.1953e-02 4.1065e-02 -3.8437e-02" rpy="0 0 0"/>
      <mass value="1.225946"/>
      <inertia ixx="3.5549e-02" ixy="-2.1170e-03" ixz="-4.0370e-03"
               iyy="2.9474e-02" iyz="2.2900e-04" izz="8.6270e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><drake:capsule radius="0.05" length="0.18"/></geometry>
      <material name="panda_white"/>
    </visual>
    <collision name="panda_link5_body">
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><drake:capsule radius="0.05" length="0.18"/></geometry>
    </collision>
  </link>

  <link name="panda_link6">
    <inertial>
      <origin xyz="6.0149e-02 -1.4117e-02 -1.0517e-02" rpy="0 0 0"/>
      <mass value="1.666555"/>
      <inertia ixx="1.9640e-03" ixy="1.0900e-04" ixz="-1.1580e-03"
               iyy="4.3540e-03" iyz="3.4100e-04" izz="5.4330e-03"/>
    </inertial>
    <visual>
      <origin xyz="0.044 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><drake:capsule radius="0.05" length="0.088"/></geometry>
      <material name="panda_grey"/>
    </visual>
    <collision name="panda_link6_body">
      <origin xyz="0.044 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><drake:capsule radius="0.05" length="0.088"/></geometry>
    </collision>
  </link>

  <link name="panda_link7">
    <inertial>
      <origin xyz="1.0517e-02 -4.252e-03 6.1597e-02" rpy="0 0 0"/>
      <mass value="0.735522"/>
      <inertia ixx="1.2516e-02" ixy="-4.2800e-04" ixz="-1.1960e-03"
               iyy="1.0027e-02" iyz="-7.4100e-04" izz="4.8150e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><drake:capsule radius="0.04" length="0.06"/></geometry>
      <material name="panda_white"/>
    </visual>
    <collision name="panda_link7_body">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><drake:capsule radius="0.04" length="0.06"/></geometry>
    </collision>
  </link>

  <!-- The flange: its frame is where the hand mounts. Massless; welded to panda_link7. -->
  <link name="panda_link8"/>

  <joint name="panda_joint1" type="revolute">
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint8" type="fixed">
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
  </joint>

  <!-- One torque actuator per joint; Drake takes the effort limit from <limit effort>. -->
  <transmission name="panda_transmission1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="panda_motor1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="panda_transmission2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="panda_motor2"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="panda_transmission3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="panda_motor3"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="panda_transmission4">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint4"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="panda_motor4"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="panda_transmission5">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint5"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="panda_motor5"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="panda_transmission6">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint6"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="panda_motor6"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="panda_transmission7">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint7"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="panda_motor7"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>

  <!-- The wrist primitives of links 5-7 sit within millimetres of each other at many
       in-limit configurations (the real links nest); their contacts would be spurious. -->
  <drake:collision_filter_group name="panda_wrist">
    <drake:member link="panda_link5"/>
    <drake:member link="panda_link6"/>
    <drake:member link="panda_link7"/>
    <drake:ignored_collision_filter_group name="panda_wrist"/>
  </drake:collision_filter_group>
</robot>
