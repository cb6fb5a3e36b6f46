"""Where a four-valve trial's time goes: cProfile's own time per file (BENCHMARKS.md).

    OMP_NUM_THREADS=1 python scripts/profile_trial.py METHOD SECONDS

The first SECONDS simulated seconds of trial 0 of seed 0 (default scene), after a short
warm-up trial; prints the total and the 30 largest entries by file or built-in.
"""

import argparse
import collections
import cProfile
import os
import pstats

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("method", choices=["iterative", "nn", "direct"])
    ap.add_argument("seconds", type=float)
    args = ap.parse_args(argv)
    from drake_teleop.tasks.valve import fits as valve_fits
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trials as valve_trials
    from drake_teleop.tasks.valve.experiment_config import (
        SceneChoiceConfig,
        ValveExperimentConfig,
    )
    from drake_teleop.tasks.valve.trial import run_trial

    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    mapping, info = valve_fits.fit_mapping(args.method, valve_trials.perturb_scene(scene, trial))
    one_valve = ValveExperimentConfig(scene=SceneChoiceConfig(valves=1))
    run_trial(scene, args.method, trial, one_valve, mapping=mapping, fit_info=info, t_max=0.5)
    profile = cProfile.Profile()
    profile.enable()
    m, _, _ = run_trial(
        scene, args.method, trial, mapping=mapping, fit_info=info, t_max=args.seconds
    )
    profile.disable()
    by_file = collections.Counter()
    for (f, _, fn), (_, _, own, _, _) in pstats.Stats(profile).stats.items():
        key = f.split("site-packages/")[-1].split("drake_teleop/")[-1] if "/" in f else fn
        by_file[key] += own
    print(
        f"total {sum(by_file.values()):.2f} s for {args.seconds} s; "
        f"cpu rtf {m['cpu_real_time_factor']:.2f}"
    )
    for key, own in by_file.most_common(30):
        print(f"{own:7.2f}  {key}")


if __name__ == "__main__":
    main()
