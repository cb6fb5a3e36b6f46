# The rate at which the mappings are evaluated and the references held
# (100 Hz is the paper's; 1000 evaluates them at every 1 ms control tick). One valve,
# trial 0 of seed 0. DEVIATIONS.md item 3; reproduce with
#   drake-teleop sweep studies/reference_rate.yaml --workers 2 --out runs/studies/reference_rate
name: reference_rate
scene: default
methods: [iterative, nn, direct]
trials: 1
seed: 0
valves: 1
grid:
  run.reference_rate_hz: [50.0, 100.0, 250.0, 1000.0]
