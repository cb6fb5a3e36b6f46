# A small study: the iterative mapping's mu against the NN and direct baselines, one valve.
# drake-teleop sweep studies/example.yaml --out runs/example
name: example
scene: default
methods: [iterative, nn, direct]
trials: 3
seed: 0
valves: 1
grid:
  fit.iterative.mu: [0.4, 0.6]   # an iterative fit setting: the other methods run once
