# Duration and success of the camera operator against its perception
# error (`--perception-scale`: 1 is 10 mm along the line of sight, 3 mm across, 3 deg per
# axis; the three scaled together), every method, one valve per trial.
# DEVIATIONS.md item 5; docs/figures/camera_sensitivity.png is drawn from its results by
#   drake-teleop sweep studies/camera_sensitivity.yaml --workers 2 --out runs/studies/camera_sensitivity
#   python scripts/table2_study.py report --runs runs/studies --figures docs/figures
name: camera_sensitivity
scene: default
methods: [direct, iterative, nn]
trials: 10
seed: 0
valves: 1
grid:
  operator.kind: [camera]
  operator.camera.error_scale: [0.0, 1.0, 2.0, 4.0]
