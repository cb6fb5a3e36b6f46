# Larger local/remote differences than the default scene: the remote block is shifted by
# ~10 cm, raised 8 cm and turned 35 degrees, and its valves are re-arranged and tilted further
# (up to 30 degrees), flush on the block and spaced so that the hand turning one valve
# clears its neighbours. Conventions as in default.yaml.
name: large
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
  block: {xyz: [0.55, -0.06, 0.21], rpy_deg: [0.0, 0.0, -35.0]}
  block_size: [0.24, 0.46, 0.42]
  valves:
    - {xyz: [-0.09, 0.21, 0.21], rpy_deg: [25.0, 0.0, 0.0], handle_deg: 220.0}
    - {xyz: [-0.08, -0.05, 0.21], rpy_deg: [0.0, -30.0, 0.0], handle_deg: 200.0}
    - {xyz: [0.10, 0.03, 0.21], rpy_deg: [-20.0, -15.0, 0.0], handle_deg: 210.0}
    - {xyz: [0.08, -0.20, 0.21], rpy_deg: [0.0, -25.0, 0.0], handle_deg: 190.0}
