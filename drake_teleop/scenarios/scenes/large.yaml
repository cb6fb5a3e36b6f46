# Larger local/remote differences than the default scene: the remote block is shifted
# by ~10 cm, turned 40 degrees, and its valves are re-arranged and tilted further.
name: large
turn_deg: 90.0
local:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  block: {xyz: [0.66, 0.0, 0.17], rpy_deg: [0.0, 0.0, 0.0]}
  block_size: [0.16, 0.50, 0.34]
  valves:
    - {xyz: [-0.02, 0.13, 0.17], rpy_deg: [0.0, 0.0, 0.0]}
    - {xyz: [-0.02, -0.13, 0.17], rpy_deg: [0.0, 0.0, 0.0]}
    - {xyz: [-0.08, 0.13, 0.06], rpy_deg: [0.0, -90.0, 0.0]}
    - {xyz: [-0.08, -0.13, 0.06], rpy_deg: [0.0, -90.0, 0.0]}
remote:
  base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  block: {xyz: [0.58, -0.08, 0.24], rpy_deg: [0.0, 0.0, -35.0]}
  block_size: [0.16, 0.50, 0.48]
  valves:
    - {xyz: [-0.02, 0.16, 0.24], rpy_deg: [25.0, 0.0, 45.0]}
    - {xyz: [-0.03, -0.12, 0.24], rpy_deg: [0.0, -25.0, -40.0]}
    - {xyz: [-0.08, 0.10, -0.02], rpy_deg: [0.0, -65.0, 30.0]}
    - {xyz: [-0.08, -0.16, 0.10], rpy_deg: [15.0, -90.0, 0.0]}
