# The default scene, but the local block moves during the task: after the
# second valve, while the operator's hand is in free space (retreat and transfer), it
# slides 6 cm toward the robot and turns 15 degrees about its vertical axis over 1 s. The
# remote block stays. Event times are in the nominal script's time (a trial's operator
# speed scales them, see valve_trials.perturb_scene). The mapping methods see the move
# only through the ObjectPoseEstimator and re-fit online (MappingUpdater).
name: moving_local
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
events:
  - {time_s: 22.8, side: local, duration_s: 1.0, block: {xyz: [-0.06, 0.0, 0.0], rpy_deg: [0.0, 0.0, 15.0]}}
