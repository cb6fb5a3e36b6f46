# The paper's explanation of NN < iterative force (a slower evaluation,
# a lower update rate). A mapped reference arrives only after its evaluation's latency and
# the next evaluation starts only then. The paper's Table I times, forward + velocity:
# iterative 5.54 / 49.4 / 348 ms, NN 1.55 / 1.67 / 1.63 ms for N_s = 1 / 10 / 100 (the NN's
# all round up to the same 2 ms tick, so 1.55 stands for them); 11.84 ms is the iterative
# method's both paths one after the other at N_s = 1 (0.44 + 5.1 + 1.2 + 5.1); `measured`
# uses each evaluation's wall-clock time (load-dependent). One valve, trial 0 of seed 0.
# DEVIATIONS.md item 4; reproduce with
#   drake-teleop sweep studies/eval_latency.yaml --workers 2 --out runs/studies/eval_latency
name: eval_latency
scene: default
methods: [iterative, nn]
trials: 1
seed: 0
valves: 1
grid:
  run.eval_latency: [none, measured, "1.55", "5.54", "11.84", "49.4", "348"]
