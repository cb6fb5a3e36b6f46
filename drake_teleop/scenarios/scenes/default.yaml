# The default valve scene (paper Fig. 1): each side a Panda and a block carrying four
# valves. Poses are in each side's world frame (metres, roll-pitch-yaw in degrees); valve
# poses are relative to their block. Valve frame: z is the valve axis (pointing out of the
# block, towards the robot or up); the handle bar lies along x at angle 0.
name: default
turn_deg: 90.0
local:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  block: {xyz: [0.66, 0.0, 0.17], rpy_deg: [0.0, 0.0, 0.0]}
  block_size: [0.16, 0.50, 0.34]
  valves:
    # two on the top face, axis up
    - {xyz: [-0.02, 0.13, 0.17], rpy_deg: [0.0, 0.0, 0.0]}
    - {xyz: [-0.02, -0.13, 0.17], rpy_deg: [0.0, 0.0, 0.0]}
    # two on the front face, axis towards the robot (-x of the block)
    - {xyz: [-0.08, 0.13, 0.06], rpy_deg: [0.0, -90.0, 0.0]}
    - {xyz: [-0.08, -0.13, 0.06], rpy_deg: [0.0, -90.0, 0.0]}
remote:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  block: {xyz: [0.62, 0.05, 0.20], rpy_deg: [0.0, 0.0, 20.0]}
  block_size: [0.16, 0.50, 0.40]
  valves:
    - {xyz: [-0.01, 0.10, 0.20], rpy_deg: [15.0, 0.0, 30.0]}
    - {xyz: [-0.03, -0.15, 0.20], rpy_deg: [0.0, -15.0, 15.0]}
    - {xyz: [-0.08, 0.15, 0.02], rpy_deg: [0.0, -75.0, 0.0]}
    - {xyz: [-0.08, -0.10, 0.08], rpy_deg: [0.0, -90.0, 25.0]}
