# The default scene plus a via-point (the paper's Discussion): after the first valve the
# operator's hand passes through a point above and between the valves, which the mapping
# carries to a point on the remote side placed elsewhere (6 cm toward the base and 5 cm
# to the left of where the grasps' own mapping would take it), with no orientation
# constraint (orientation weight 0). Everything else is the default scene.
name: viapoint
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
via_points:
  - {local: [0.46, 0.0, 0.50], remote: [0.42, 0.08, 0.52], after_valve: 0}
