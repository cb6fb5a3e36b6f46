"""Whole-trial wall time of the two ways to evaluate the arms' control stacks (BENCHMARKS.md).

    OMP_NUM_THREADS=1 python scripts/arm_control_trial.py [METHOD] [--valves N] [--pairs K]

Runs trial 0 of seed 0 on the default scene (the first ``N`` valves, default 1) in one
process, alternating ``arm_control: systems`` (the default) and ``fused`` ``K`` times
(default 3) so that both see the same machine load, and prints one JSON line: each run's
wall and CPU seconds, the median ratios systems / fused and the largest difference of
the logged joint torques and arm states between the two.
"""

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("method", nargs="?", choices=["iterative", "nn", "direct"], default="direct")
    ap.add_argument("--valves", type=int, default=1)
    ap.add_argument("--pairs", type=int, default=3)
    args = ap.parse_args(argv)
    import numpy as np

    from drake_teleop.tasks.valve import fits as valve_fits
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trials as valve_trials
    from drake_teleop.tasks.valve.experiment_config import ValveExperimentConfig
    from drake_teleop.tasks.valve.trial import run_trial

    cfg = ValveExperimentConfig()
    cfg.scene.valves = args.valves
    cfg.run.parallel_sides = False
    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    mapping, info = valve_fits.fit_mapping(args.method, valve_trials.perturb_scene(scene, trial))
    runs = {"systems": [], "fused": []}
    logs = {}
    for _ in range(args.pairs):
        for arm_control in ("systems", "fused"):

            def hook(config, arm_control=arm_control):
                config.arm_control = arm_control

            w0, c0 = time.perf_counter(), time.process_time()
            metrics, _, logs[arm_control] = run_trial(
                scene, args.method, trial, cfg, mapping=mapping, fit_info=info, config_hook=hook
            )
            runs[arm_control].append(
                {
                    "wall_s": round(time.perf_counter() - w0, 2),
                    "cpu_s": round(time.process_time() - c0, 2),
                    "sim_s": metrics["sim_time_s"],
                    "done": metrics["done"],
                }
            )
    med = {
        k: {m: float(np.median([r[m] for r in v])) for m in ("wall_s", "cpu_s")}
        for k, v in runs.items()
    }
    diff = {
        name: float(np.abs(logs["systems"][name] - logs["fused"][name]).max())
        for side in ("local", "remote")
        for name in (f"{side}_joint_torque", f"{side}_arm_state")
    }
    out = {
        "method": args.method,
        "valves": args.valves,
        "runs": runs,
        "wall_ratio_systems_over_fused": round(
            med["systems"]["wall_s"] / med["fused"]["wall_s"], 3
        ),
        "cpu_ratio_systems_over_fused": round(med["systems"]["cpu_s"] / med["fused"]["cpu_s"], 3),
        "max_abs_log_difference": diff,
        "loadavg": os.getloadavg(),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
