# The Table II analog with an operator who aims by noisy looks
# (`--operator camera`; through a 150 ms video of the remote side for the direct baseline).
# Ten trials per method, all four valves.
# DEVIATIONS.md item 5; reproduce with
#   drake-teleop sweep studies/camera_table2.yaml --workers 2 --out runs/studies/camera_table2
name: camera_table2
scene: default
methods: [iterative, nn, direct]
trials: 10
seed: 0
valves: 4
grid:
  operator.kind: [camera]
