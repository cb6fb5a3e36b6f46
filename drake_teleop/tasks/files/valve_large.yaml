# Larger local/remote differences than the valve task: the remote block is shifted by
# ~10 cm, raised 8 cm and turned 35 degrees, and its valves are re-arranged and tilted
# further (up to 30 degrees), flush on the block and spaced so that the hand turning one
# valve clears its neighbours. Conventions as in valve.yaml; the same scene as
# --scene large.
name: valve_large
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
      model: {kind: box, size: [0.24, 0.46, 0.42]}
      pose: {xyz: [0.55, -0.06, 0.21], rpy_deg: [0.0, 0.0, -35.0]}
      kind: welded
    - name: valve0
      model: {kind: valve, handle_deg: 220.0}
      parent: block
      pose: {xyz: [-0.09, 0.21, 0.21], rpy_deg: [25.0, 0.0, 0.0]}
      kind: welded
    - name: valve1
      model: {kind: valve, handle_deg: 200.0}
      parent: block
      pose: {xyz: [-0.08, -0.05, 0.21], rpy_deg: [0.0, -30.0, 0.0]}
      kind: welded
    - name: valve2
      model: {kind: valve, handle_deg: 210.0}
      parent: block
      pose: {xyz: [0.10, 0.03, 0.21], rpy_deg: [-20.0, -15.0, 0.0]}
      kind: welded
    - name: valve3
      model: {kind: valve, handle_deg: 190.0}
      parent: block
      pose: {xyz: [0.08, -0.20, 0.21], rpy_deg: [0.0, -25.0, 0.0]}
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
