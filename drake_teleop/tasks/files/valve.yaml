# The valve task (paper Fig. 1), the valve experiment's default (drake-teleop valve): each
# side a Panda and a block carrying four valves that stand at different poses on the two
# sides. Poses are in each side's world frame (metres; roll-pitch-yaw in degrees, Drake's
# RollPitchYaw); a valve's pose is relative to its parent block. Valve frame: z is the valve
# axis (pointing up out of the block, tilted on the remote side); the handle bar lies along
# x at angle 0, and handle_deg turns the valve frame about its axis. handle_deg = 180 puts
# the Panda's wrist (joint 7) mid-range halfway through the 90 degree turn, so the whole
# turn keeps > 0.8 rad from the joint limits (checked with Drake's InverseKinematics).
# Valves stand >= 0.19 m apart and flush on the block: the hand turning one must clear the
# others' handles and base plates. Each valve carries the frame VALVE.grasp (the end
# effector pinching its handle); the mapping is fitted on those frames, paired by name.
# The same scene as drake-teleop valve --scene default (tests/test_task_files.py).
name: valve
local:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  objects:
    - name: block
      model: {kind: box, size: [0.28, 0.40, 0.28]}
      pose: {xyz: [0.59, 0.0, 0.14], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - name: valve0
      model: {kind: valve, handle_deg: 180.0}
      parent: block
      pose: {xyz: [-0.10, 0.12, 0.14], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - name: valve1
      model: {kind: valve, handle_deg: 180.0}
      parent: block
      pose: {xyz: [-0.10, -0.12, 0.14], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - name: valve2
      model: {kind: valve, handle_deg: 180.0}
      parent: block
      pose: {xyz: [0.10, 0.12, 0.14], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - name: valve3
      model: {kind: valve, handle_deg: 180.0}
      parent: block
      pose: {xyz: [0.10, -0.12, 0.14], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
remote:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  objects:
    - name: block
      model: {kind: box, size: [0.28, 0.44, 0.34]}
      pose: {xyz: [0.56, 0.04, 0.17], rpy_deg: [0.0, 0.0, 20.0]}
      kind: welded
    - name: valve0
      model: {kind: valve, handle_deg: 200.0}
      parent: block
      pose: {xyz: [-0.09, 0.13, 0.17], rpy_deg: [15.0, 0.0, 0.0]}
      kind: welded
    - name: valve1
      model: {kind: valve, handle_deg: 150.0}
      parent: block
      pose: {xyz: [-0.10, -0.12, 0.17], rpy_deg: [0.0, -15.0, 0.0]}
      kind: welded
    - name: valve2
      model: {kind: valve, handle_deg: 180.0}
      parent: block
      pose: {xyz: [0.10, 0.10, 0.17], rpy_deg: [-10.0, -10.0, 0.0]}
      kind: welded
    - name: valve3
      model: {kind: valve, handle_deg: 170.0}
      parent: block
      pose: {xyz: [0.09, -0.12, 0.17], rpy_deg: [0.0, -20.0, 0.0]}
      kind: welded
# The scripted operator's plan, per valve: a pre-grasp 10 cm back along the grasp
# frame's approach axis, the grasp, the turn, the retreat (via-points after it).
plan:
  - {step: reach, frame: valve0.grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: valve0.grasp}
  - {step: grasp, object: valve0}
  - {step: turn, object: valve0, degrees: 90.0}
  - {step: release}
  - {step: reach, frame: valve0.grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: valve1.grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: valve1.grasp}
  - {step: grasp, object: valve1}
  - {step: turn, object: valve1, degrees: 90.0}
  - {step: release}
  - {step: reach, frame: valve1.grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: valve2.grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: valve2.grasp}
  - {step: grasp, object: valve2}
  - {step: turn, object: valve2, degrees: 90.0}
  - {step: release}
  - {step: reach, frame: valve2.grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: valve3.grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: valve3.grasp}
  - {step: grasp, object: valve3}
  - {step: turn, object: valve3, degrees: 90.0}
  - {step: release}
  - {step: reach, frame: valve3.grasp, offset: [0.0, 0.0, -0.10]}
# A trial succeeds when every remote valve turned at least 85 degrees.
success:
  - {check: turned, object: valve0, at_least_deg: 85.0}
  - {check: turned, object: valve1, at_least_deg: 85.0}
  - {check: turned, object: valve2, at_least_deg: 85.0}
  - {check: turned, object: valve3, at_least_deg: 85.0}
