# What the controller's two additions to the paper's law do to the operator.
# The local robot's joint damping (0: the paper's law; 0.3; 1: our default, standing in for
# a real Panda's joint friction) and its null-space posture spring (2 Nm/rad, our default;
# 0: off), every method, one valve per trial; the remote robot keeps its defaults.
# The sweep's aggregate.md lists the operator force per phase of the script (mean +- std).
# DEVIATIONS.md item 2; reproduce with
#   drake-teleop sweep studies/controller_ablation.yaml --workers 2 --out runs/studies/controller_ablation
name: controller_ablation
scene: default
methods: [nn, iterative, direct]
trials: 10
seed: 0
valves: 1
grid:
  run.local_joint_damping: [0.0, 0.3, 1.0]
  run.local_posture_stiffness: [2.0, 0.0]
