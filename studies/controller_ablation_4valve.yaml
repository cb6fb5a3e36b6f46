# The controller ablation on the full task: its joint damping (0: the
# paper's law; 0.3) with the posture spring on, every method, all four valves, trials
# 0-2; D_j = 1 (the default) is the Table II analog itself (studies/table2.yaml), whose
# trials 0-2 are the same trials. DEVIATIONS.md item 2; reproduce with
#   drake-teleop sweep studies/controller_ablation_4valve.yaml --workers 2 --out runs/studies/controller_ablation_4valve
name: controller_ablation_4valve
scene: default
methods: [iterative, nn, direct]
trials: 3
seed: 0
valves: 4
grid:
  run.local_joint_damping: [0.0, 0.3]
