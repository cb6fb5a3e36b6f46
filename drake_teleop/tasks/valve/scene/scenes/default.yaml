# The default valve scene (paper Fig. 1): each side a Panda and a block carrying four
# valves. Poses are in each side's world frame (metres; roll-pitch-yaw in degrees, Drake's
# RollPitchYaw); valve poses are relative to their block. Valve frame: z is the valve axis
# (pointing up out of the block, tilted on the remote side); the handle bar lies along x at
# angle 0, and handle_deg turns the valve frame about its axis. handle_deg = 180 puts the
# Panda's wrist (joint 7) mid-range halfway through the 90 degree turn, so the whole turn
# keeps > 0.8 rad from the joint limits (checked with Drake's InverseKinematics). Valves
# stand >= 0.19 m apart and flush on the block (none raised above its neighbours): the
# hand turning one must clear the others' handles and base plates.
name: default
turn_deg: 90.0
local:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  block: {xyz: [0.59, 0.0, 0.14], rpy_deg: [0.0, 0.0, 0.0]}
  block_size: [0.28, 0.40, 0.28]
  valves:
    - {xyz: [-0.10, 0.12, 0.14], rpy_deg: [0.0, 0.0, 0.0], handle_deg: 180.0}
    - {xyz: [-0.10, -0.12, 0.14], rpy_deg: [0.0, 0.0, 0.0], handle_deg: 180.0}
    - {xyz: [0.10, 0.12, 0.14], rpy_deg: [0.0, 0.0, 0.0], handle_deg: 180.0}
    - {xyz: [0.10, -0.12, 0.14], rpy_deg: [0.0, 0.0, 0.0], handle_deg: 180.0}
remote:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  block: {xyz: [0.56, 0.04, 0.17], rpy_deg: [0.0, 0.0, 20.0]}
  block_size: [0.28, 0.44, 0.34]
  valves:
    - {xyz: [-0.09, 0.13, 0.17], rpy_deg: [15.0, 0.0, 0.0], handle_deg: 200.0}
    - {xyz: [-0.10, -0.12, 0.17], rpy_deg: [0.0, -15.0, 0.0], handle_deg: 150.0}
    - {xyz: [0.10, 0.10, 0.17], rpy_deg: [-10.0, -10.0, 0.0], handle_deg: 180.0}
    - {xyz: [0.09, -0.12, 0.17], rpy_deg: [0.0, -20.0, 0.0], handle_deg: 170.0}
