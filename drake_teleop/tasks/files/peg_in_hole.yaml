# Peg in hole: a 2 x 2 cm peg picked from a table and put into the square hole of a fixture
# (2.6 cm across: 3 mm of clearance on each side), so the mapping must be exact where the
# peg goes in. The remote fixture stands elsewhere on a table placed and turned otherwise
# (the fixture turned -25 degrees, the peg 30), so no fixed transform takes one side to the
# other. The fixture is a plate with four walls around the hole (welded to it). Poses are
# in each side's world frame (metres; roll-pitch-yaw in degrees), an object's relative to
# its parent. Frames: peg_grasp pinches the peg 1 cm below its top; peg_drop is where that
# grasp frame is with the peg standing on the plate in the hole, peg_in_hole the peg's own
# pose there, peg_above where the insertion starts.
# Runs with python -m drake_teleop.tasks.pick.trials peg_in_hole.
name: peg_in_hole
local:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  objects:
    - name: table
      model: {kind: box, size: [0.5, 0.8, 0.04], colour: [0.6, 0.5, 0.4, 1.0]}
      pose: {xyz: [0.55, 0.0, 0.08], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - &fixture
      name: fixture
      model: {kind: box, size: [0.1, 0.1, 0.005], colour: [0.3, 0.3, 0.35, 1.0]}
      parent: table
      pose: {xyz: [0.0, -0.2, 0.0225], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - &wall_left
      name: wall_left
      model: {kind: box, size: [0.1, 0.037, 0.04], colour: [0.3, 0.3, 0.35, 1.0]}
      parent: fixture
      pose: {xyz: [0.0, 0.0315, 0.0225], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - &wall_right
      name: wall_right
      model: {kind: box, size: [0.1, 0.037, 0.04], colour: [0.3, 0.3, 0.35, 1.0]}
      parent: fixture
      pose: {xyz: [0.0, -0.0315, 0.0225], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - &wall_front
      name: wall_front
      model: {kind: box, size: [0.037, 0.026, 0.04], colour: [0.3, 0.3, 0.35, 1.0]}
      parent: fixture
      pose: {xyz: [0.0315, 0.0, 0.0225], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - &wall_back
      name: wall_back
      model: {kind: box, size: [0.037, 0.026, 0.04], colour: [0.3, 0.3, 0.35, 1.0]}
      parent: fixture
      pose: {xyz: [-0.0315, 0.0, 0.0225], rpy_deg: [0.0, 0.0, 0.0]}
      kind: welded
    - name: peg
      model: {kind: box, size: [0.02, 0.02, 0.08], mass_kg: 0.05, colour: [0.9, 0.5, 0.1, 1.0]}
      parent: table
      pose: {xyz: [0.0, 0.12, 0.06], rpy_deg: [0.0, 0.0, 0.0]}
      kind: free
  frames: &frames
    - {name: peg_grasp, object: peg, pose: {xyz: [0.0, 0.0, 0.03], rpy_deg: [180.0, 0.0, 0.0]}}
    - {name: peg_in_hole, object: fixture, pose: {xyz: [0.0, 0.0, 0.0425], rpy_deg: [0.0, 0.0, 0.0]}}
    - {name: peg_drop, object: fixture, pose: {xyz: [0.0, 0.0, 0.0725], rpy_deg: [180.0, 0.0, 0.0]}}
    # 5 cm above peg_drop: a fitted pair here makes the mapping exact where the insertion
    # starts (5 cm off the fitted frames a mapping turning the peg by 55 degrees between
    # the table and the fixture put the remote hand 2 cm off the hole).
    - {name: peg_above, object: fixture, pose: {xyz: [0.0, 0.0, 0.1225], rpy_deg: [180.0, 0.0, 0.0]}}
remote:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  objects:
    - name: table
      model: {kind: box, size: [0.5, 0.8, 0.04], colour: [0.6, 0.5, 0.4, 1.0]}
      pose: {xyz: [0.55, 0.05, 0.10], rpy_deg: [0.0, 0.0, 10.0]}
      kind: welded
    - <<: *fixture
      pose: {xyz: [0.06, -0.22, 0.0225], rpy_deg: [0.0, 0.0, -25.0]}
    - *wall_left
    - *wall_right
    - *wall_front
    - *wall_back
    - name: peg
      model: {kind: box, size: [0.02, 0.02, 0.08], mass_kg: 0.05, colour: [0.9, 0.5, 0.1, 1.0]}
      parent: table
      pose: {xyz: [-0.04, 0.14, 0.06], rpy_deg: [0.0, 0.0, 30.0]}
      kind: free
  frames: *frames
# The scripted operator's plan: a pre-grasp 10 cm above, the grasp, a 12 cm lift, a carry to
# peg_above (the peg's bottom 1 cm above the walls), the insertion down to 5 mm above the
# plate, the release and a retreat.
plan:
  - {step: reach, frame: peg_grasp, offset: [0.0, 0.0, -0.10]}
  - {step: reach, frame: peg_grasp}
  - {step: grasp, object: peg}
  - {step: lift, height_m: 0.12}
  - {step: carry, frame: peg_above}
  - {step: place, frame: peg_drop, offset: [0.0, 0.0, -0.005]}
  - {step: release}
  - {step: reach, frame: peg_drop, offset: [0.0, 0.0, -0.10]}
# A trial succeeds when the remote peg stands in the hole on the plate: within 5 mm (it
# cannot be further and inside) and 10 degrees of its inserted pose, upright, none dropped.
success:
  - {check: at_frame, object: peg, frame: peg_in_hole, distance_m: 0.005, angle_deg: 10.0}
  - {check: upright, object: peg, angle_deg: 10.0}
  - {check: not_dropped}
