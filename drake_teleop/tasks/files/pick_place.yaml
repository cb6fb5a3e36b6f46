# Pick-and-place: three objects of different shapes (a block, a can, a slab) moved from a
# table into three slots of a tray. The remote table stands 5 cm further left, 2 cm higher
# and turned 10 degrees; on it the objects stand elsewhere and turned (the slab by -20
# degrees, the block by 25) and so does the tray (turned -15 degrees). Poses are in each
# side's world frame (metres; roll-pitch-yaw in degrees), an object's relative to its
# parent. Frames: OBJECT_grasp is the end effector pinching the object 1 cm below its top
# (z pointing down into it, the fingers closing along y; well above the centre of mass, so
# the held object hangs stably from the pinch even when the hand arrives a centimetre
# deep), SLOT_drop where that grasp frame is when the
# object stands in its slot, SLOT the object's own pose there (what success checks).
# Runs with python -m drake_teleop.tasks.pick.trials pick_place (docs/tasks.md).
name: pick_place
local:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  objects:
    - name: table
      model: {kind: box, size: [0.5, 0.8, 0.04], colour: [0.6, 0.5, 0.4, 1.0]}
      pose: {xyz: [0.55, 0.0, 0.08], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - name: tray
      model: {kind: box, size: [0.36, 0.12, 0.01], colour: [0.2, 0.4, 0.8, 1.0]}
      parent: table
      pose: {xyz: [0.0, -0.22, 0.025], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - name: block
      model: {kind: box, size: [0.03, 0.03, 0.08], mass_kg: 0.08, colour: [0.8, 0.2, 0.2, 1.0]}
      parent: table
      pose: {xyz: [-0.12, 0.12, 0.06], rpy_deg: [0.0, 0.0, 0.0]}
      kind: free
    - name: can
      model: {kind: cylinder, size: [0.015, 0.08], mass_kg: 0.08, colour: [0.2, 0.7, 0.3, 1.0]}
      parent: table
      pose: {xyz: [0.0, 0.14, 0.06], rpy_deg: [0.0, 0.0, 0.0]}
      kind: free
    - name: slab
      model: {kind: box, size: [0.06, 0.025, 0.07], mass_kg: 0.08, colour: [0.9, 0.7, 0.1, 1.0]}
      parent: table
      pose: {xyz: [0.12, 0.10, 0.055], rpy_deg: [0.0, 0.0, 0.0]}
      kind: free
  frames: &frames
    - {name: block_grasp, object: block, pose: {xyz: [0.0, 0.0, 0.03], rpy_deg: [180.0, 0.0, 0.0]}}
    - {name: can_grasp, object: can, pose: {xyz: [0.0, 0.0, 0.03], rpy_deg: [180.0, 0.0, 0.0]}}
    - {name: slab_grasp, object: slab, pose: {xyz: [0.0, 0.0, 0.025], rpy_deg: [180.0, 0.0, 0.0]}}
    - {name: slot_block, object: tray, pose: {xyz: [-0.1, 0.0, 0.045], rpy_deg: [0.0, 0.0, 0.0]}}
    - {name: slot_can, object: tray, pose: {xyz: [0.0, 0.0, 0.045], rpy_deg: [0.0, 0.0, 0.0]}}
    - {name: slot_slab, object: tray, pose: {xyz: [0.1, 0.0, 0.04], rpy_deg: [0.0, 0.0, 0.0]}}
    - {name: slot_block_drop, object: tray, pose: {xyz: [-0.1, 0.0, 0.075], rpy_deg: [180.0, 0.0, 0.0]}}
    - {name: slot_can_drop, object: tray, pose: {xyz: [0.0, 0.0, 0.075], rpy_deg: [180.0, 0.0, 0.0]}}
    - {name: slot_slab_drop, object: tray, pose: {xyz: [0.1, 0.0, 0.065], rpy_deg: [180.0, 0.0, 0.0]}}
remote:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  objects:
    - name: table
      model: {kind: box, size: [0.5, 0.8, 0.04], colour: [0.6, 0.5, 0.4, 1.0]}
      pose: {xyz: [0.55, 0.05, 0.10], rpy_deg: [0.0, 0.0, 10.0]}
      kind: welded
    - name: tray
      model: {kind: box, size: [0.36, 0.12, 0.01], colour: [0.2, 0.4, 0.8, 1.0]}
      parent: table
      pose: {xyz: [0.03, -0.24, 0.025], rpy_deg: [0.0, 0.0, -15.0]}
      kind: welded
    - name: block
      model: {kind: box, size: [0.03, 0.03, 0.08], mass_kg: 0.08, colour: [0.8, 0.2, 0.2, 1.0]}
      parent: table
      pose: {xyz: [-0.03, 0.09, 0.06], rpy_deg: [0.0, 0.0, 25.0]}
      kind: free
    - name: can
      model: {kind: cylinder, size: [0.015, 0.08], mass_kg: 0.08, colour: [0.2, 0.7, 0.3, 1.0]}
      parent: table
      pose: {xyz: [0.06, 0.20, 0.06], rpy_deg: [0.0, 0.0, 0.0]}
      kind: free
    - name: slab
      model: {kind: box, size: [0.06, 0.025, 0.07], mass_kg: 0.08, colour: [0.9, 0.7, 0.1, 1.0]}
      parent: table
      pose: {xyz: [0.16, 0.05, 0.055], rpy_deg: [0.0, 0.0, -20.0]}
      kind: free
  frames: *frames
# The scripted operator's plan, per object: a pre-grasp 10 cm above, the grasp, a 10 cm
# lift, a carry to 5 cm above the slot, the place (1 cm above: the object drops onto the
# tray rather than being pressed into it), the release and a retreat.
plan:
  - {step: reach, frame: block_grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: block_grasp}
  - {step: grasp, object: block}
  - {step: lift, height_m: 0.10}
  - {step: carry, frame: slot_block_drop, offset: [0.0, 0.0, -0.05]}
  - {step: place, frame: slot_block_drop, offset: [0.0, 0.0, -0.01]}
  - {step: release}
  - {step: reach, frame: slot_block_drop, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: can_grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: can_grasp}
  - {step: grasp, object: can}
  - {step: lift, height_m: 0.10}
  - {step: carry, frame: slot_can_drop, offset: [0.0, 0.0, -0.05]}
  - {step: place, frame: slot_can_drop, offset: [0.0, 0.0, -0.01]}
  - {step: release}
  - {step: reach, frame: slot_can_drop, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: slab_grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: slab_grasp}
  - {step: grasp, object: slab}
  - {step: lift, height_m: 0.10}
  - {step: carry, frame: slot_slab_drop, offset: [0.0, 0.0, -0.05]}
  - {step: place, frame: slot_slab_drop, offset: [0.0, 0.0, -0.01]}
  - {step: release}
  - {step: reach, frame: slot_slab_drop, offset: [0.0, 0.0, -0.10]}
# A trial succeeds when every remote object stands in its slot within 1 cm and 10 degrees,
# upright, and none fell.
success:
  - {check: at_frame, object: block, frame: slot_block, distance_m: 0.01, angle_deg: 10.0}
  - {check: at_frame, object: can, frame: slot_can, distance_m: 0.01, angle_deg: 10.0}
  - {check: at_frame, object: slab, frame: slot_slab, distance_m: 0.01, angle_deg: 10.0}
  - {check: upright, object: block, angle_deg: 10.0}
  - {check: upright, object: can, angle_deg: 10.0}
  - {check: upright, object: slab, angle_deg: 10.0}
  - {check: not_dropped}
