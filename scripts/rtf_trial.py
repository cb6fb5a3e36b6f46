"""Real-time factor of one full four-valve trial (BENCHMARKS.md).

    OMP_NUM_THREADS=1 python scripts/rtf_trial.py METHOD [--contact-approximation A] [--t-max S]
        [--parallel-sides]

Trial 0 of seed 0 on the default scene, the NN mapping from the cache, after a short
one-valve warm-up trial (so numba's compile is not counted); prints one JSON line.
``--t-max`` stops the trial after S simulated seconds (for profiles of its first part);
``--parallel-sides`` runs each side in its own process and also prints how long each
process waited for the other (``local_wait_s``, ``remote_wait_s``).
"""

import argparse
import json
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("method", choices=["iterative", "nn", "direct"])
    ap.add_argument(
        "--contact-approximation", default="sap", choices=["sap", "tamsi", "lagged", "similar"]
    )
    ap.add_argument("--t-max", type=float, default=None, help="stop after S simulated s")
    ap.add_argument("--parallel-sides", action="store_true", help="each side in its own process")
    args = ap.parse_args(argv)
    if args.t_max is not None and not args.t_max > 0:
        ap.error(f"--t-max must be > 0 s, got {args.t_max}")
    from drake_teleop.tasks.valve import fits as valve_fits
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trials as valve_trials
    from drake_teleop.tasks.valve.trial import run_trial

    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    mapping, info = valve_fits.fit_mapping(args.method, valve_trials.perturb_scene(scene, trial))

    def hook(config):
        config.discrete_contact_approximation = args.contact_approximation

    from drake_teleop.tasks.valve.experiment_config import (
        SceneChoiceConfig,
        ValveExperimentConfig,
    )
    from drake_teleop.tasks.valve.run_options import RunConfig

    config = ValveExperimentConfig(run=RunConfig(parallel_sides=args.parallel_sides))
    one_valve = ValveExperimentConfig(
        scene=SceneChoiceConfig(valves=1), run=RunConfig(parallel_sides=args.parallel_sides)
    )
    kw = dict(mapping=mapping, fit_info=info, config_hook=hook)
    run_trial(scene, args.method, trial, one_valve, t_max=0.5, **kw)  # warm-up
    if args.t_max is not None:
        kw["t_max"] = args.t_max
    m, _, _ = run_trial(scene, args.method, trial, config, **kw)
    print(
        json.dumps(
            {
                "method": args.method,
                "contact_approximation": args.contact_approximation,
                "parallel_sides": args.parallel_sides,
                "sim_s": m["sim_time_s"],
                "wall_s": round(m["wall_time_s"], 2),
                "cpu_s": round(m["cpu_time_s"], 2),
                "rtf": round(m["real_time_factor"], 3),
                "cpu_rtf": round(m["cpu_real_time_factor"], 3),
                "remote_deg": [round(x, 1) for x in m["remote_valve_angles_deg"]],
                "force_n": round(m["force_mean_n"], 3),
                **(
                    {k: round(v, 2) for k, v in m["parallel_sides"].items()}
                    if args.parallel_sides
                    else {}
                ),
            }
        )
    )


if __name__ == "__main__":
    main()
