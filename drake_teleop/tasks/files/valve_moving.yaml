# The valve task, but the remote block moves during the task: after the second valve,
# while the operator's hand is in free space, it slides 6 cm toward the robot and turns 15
# degrees about its vertical axis over 1 s (a servoed object; the valves ride on it). Event
# times are in the nominal plan's time (a trial's operator speed scales them). The mapping
# methods see the move only through the object pose estimator and re-fit online.
# Conventions as in valve.yaml; the same scene as --scene moving.
name: valve_moving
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
      kind: servoed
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
events:
  - {time_s: 22.80, side: remote, object: block, duration_s: 1.0,
     move: {xyz: [-0.06, 0.0, 0.0], rpy_deg: [0.0, 0.0, 15.0]}}
