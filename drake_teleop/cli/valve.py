"""``drake-teleop valve``: the valve-turning experiment (paper Section VII, Table II)."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed

from drake_teleop.cli.options.link import add_link_arguments
from drake_teleop.cli.options.output import prepare_out_dir, report_trials, trials_exit_status
from drake_teleop.cli.options.robots import add_robot_arguments
from drake_teleop.cli.options.values import (
    add_no_limits_argument,
    non_negative_int,
    positive_int,
)
from drake_teleop.common import interrupt
from drake_teleop.common.config_io import load_typed_text
from drake_teleop.common.errors import (
    EXIT_OK,
    EXIT_STATUS_HELP,
)
from drake_teleop.common.manifest import (
    Manifest,
    ManifestError,
    load_manifest,
)
from drake_teleop.common.plan import announce, check_plan
from drake_teleop.hardware.options import add_interface_arguments
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.episodes.record import check_recording
from drake_teleop.tasks.valve.experiment import (
    load_experiment,
    run_experiment,
)
from drake_teleop.tasks.valve.experiment_config import (
    OPTIONS,
    OutputConfig,
    RecordConfig,
    ValveExperimentConfig,
    apply_options,
    dump_config,
    load_config,
    load_config_file,
)
from drake_teleop.tasks.valve.metrics import format_table
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import SceneError, ValveSceneConfig
from drake_teleop.teleop.handles import RobotInterfaceError

HELP = "valve-turning experiment: iterative vs NN vs direct mapping (paper Table II, Fig. 6)"

EPILOG = (
    "Every option sets a field of the experiment's config (--print-config shows it as "
    "YAML; --config FILE.yaml runs one, the options given beside it overriding its "
    "fields). Every run folder gets manifest.json (command line, the config, the scene as "
    "loaded, each trial's parameters, seeds, versions, git commit, machine, start/end "
    "time); --from-manifest reruns it. "
    + EXIT_STATUS_HELP
    + "; 1 a robot over LCM stopped mid-run (2 if it never started)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--method",
        choices=["iterative", "nn", "direct", "all"],
        help="which mapping to run (default: all three)",
    )
    parser.add_argument(
        "--trials",
        type=positive_int,
        help="trials per method; each draws valve-pose, operator and friction "
        "variations from the seed (default: 2)",
    )
    parser.add_argument("--seed", type=non_negative_int, help="seed of the trials (default: 0)")
    parser.add_argument(
        "--scene",
        help="shipped scene name (default, large, viapoint, moving, moving_local) or a YAML file",
    )
    parser.add_argument(
        "--valves",
        type=positive_int,
        help="turn only the first N valves (default: all)",
    )
    parser.add_argument(
        "--out", type=Path, help="output folder (default: a fresh folder under runs/)"
    )
    parser.add_argument(
        "--force", action="store_true", help="allow writing into an existing non-empty --out folder"
    )
    parser.add_argument(
        "--meshcat",
        action="store_true",
        help="show both worlds live in Meshcat and save an HTML replay",
    )
    parser.add_argument(
        "--no-cache", action="store_true", help="train the NN mapping even if a cached one exists"
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument(
        "--reference-rate-hz",
        type=float,
        help="rate at which the mappings are evaluated and the references held "
        "(default: 100, the paper's; 1000 evaluates them every 1 ms control tick)",
    )
    parser.add_argument(
        "--eval-latency",
        help="none (evaluation takes no simulated time, default), measured (each "
        "evaluation's wall-clock time) or a latency in ms: a mapped reference arrives only "
        "that long after its evaluation started, the next evaluation starts only then",
    )
    parser.add_argument(
        "--operator",
        choices=["ideal", "camera"],
        help="ideal: the scripted operator that knows its targets (default); camera: one "
        "that aims by noisy looks (the remote side through a 150 ms video for direct)",
    )
    parser.add_argument(
        "--perception-scale",
        type=float,
        help="with --operator camera: factor on its perception errors (default: 1)",
    )
    parser.add_argument(
        "--local-joint-damping",
        type=float,
        metavar="NMS_PER_RAD",
        help="the local robot's joint damping, standing in for a real Panda's joint "
        "friction (default: 1 Nm s/rad; 0 is the paper's control law exactly)",
    )
    parser.add_argument(
        "--local-posture-stiffness",
        type=float,
        metavar="NM_PER_RAD",
        help="the local robot's null-space posture spring toward its start posture "
        "(default: 2 Nm/rad; 0 turns it off, as in the paper's law)",
    )
    parser.add_argument(
        "--contact-approximation",
        choices=["sap", "tamsi", "lagged", "similar"],  # valve_run_config.CONTACT_APPROXIMATIONS
        help="the plants' discrete contact solver (default: sap, every reported result; "
        "tamsi is ~30%% faster and changes the contact forces, see BENCHMARKS.md)",
    )
    parser.add_argument(
        "--parallel-sides",
        nargs="?",
        const="on",
        choices=["auto", "on", "off"],  # experiment_config._PARALLEL_SIDES
        help="simulate each side in its own process, the two in lockstep at the reference "
        "samples: the same results in less wall time. auto (default): when two cores are "
        "free and the run allows it (simulated robots, the ideal operator, no --meshcat, "
        "no --record, no moving blocks), summary.json's machine.process_layout says which "
        "and why; on (the option alone): always, refused where it cannot be; off: never",
    )
    parser.add_argument(
        "--record",
        action="store_true",
        help="record every trial as an episode of a LeRobot dataset, dataset/ in the run "
        "folder (needs the lerobot extra: pip install -e '.[lerobot]')",
    )
    parser.add_argument(
        "--record-to",
        metavar="DIR",
        help="record into the LeRobot dataset in DIR instead (a new folder, or a dataset "
        "with the same features and rate: appended to)",
    )
    parser.add_argument(
        "--record-rate-hz",
        type=float,
        help="frames per simulated second of a recording (default: 30)",
    )
    parser.add_argument(
        "--cameras",
        choices=["none", "scene", "all"],  # recording_config.CAMERA_CHOICES
        help="a recording's videos: none (default: rendering costs more than the "
        "simulation), scene (a scene camera per side) or all (and a wrist camera on the "
        "remote hand), 320 x 240, rendered with Drake's VTK engine",
    )
    add_interface_arguments(parser)
    add_robot_arguments(parser, default="panda")
    add_link_arguments(parser)
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE.yaml",
        help="run the experiment this config describes (--print-config writes one); the "
        "options given beside it override its fields",
    )
    parser.add_argument(
        "--print-config",
        action="store_true",
        help="print the resolved config (YAML) on stdout and exit, running nothing",
    )
    add_no_limits_argument(parser)
    parser.add_argument(
        "--from-manifest",
        type=Path,
        default=None,
        metavar="MANIFEST",
        help="rerun the run a manifest.json describes (its config, its scene as loaded and "
        "its trials; only --out, --force, --no-plots, --meshcat, --parallel-sides and the "
        "--record options of this command line apply)",
    )
    # An option not given leaves its config field as the --config file (or the default)
    # has it; the defaults in the help texts are the config's. The shared options of
    # add_*_arguments come with argparse defaults of their own: those are dropped too.
    for action in parser._actions:  # argparse's list; set_defaults would store the marker
        if action.dest in OPTIONS:
            action.default = argparse.SUPPRESS


#: Options a rerun takes from the current command line, not from the manifest.
_RERUN_OWN_OPTIONS = (
    "out",
    "force",
    "no_plots",
    "meshcat",
    "parallel_sides",
    "record",
    "record_to",
    "record_rate_hz",
    "cameras",
)


def _from_manifest(path: Path, given: dict):
    """``(config, scene, trial_params)`` recorded in the manifest at ``path``, with the
    rerun's own options (:data:`_RERUN_OWN_OPTIONS`) of this command line."""
    data = load_manifest(path, "valve")
    cfg = data["config"]
    if not isinstance(cfg.get("experiment_yaml"), str):
        raise ManifestError(
            f"{path}: no config.experiment_yaml (a manifest of an older drake-teleop valve); "
            "rerun it with the options it lists"
        )
    config = load_config(cfg["experiment_yaml"], f"{path}: config.experiment_yaml")
    try:
        if not isinstance(cfg.get("scene_yaml"), str):
            raise KeyError("scene_yaml")
        trial_params = [valve_trials.TrialParams(**t) for t in cfg["trials"]]
    except (KeyError, TypeError) as e:
        raise ManifestError(f"{path}: config.scene_yaml / config.trials unreadable: {e}") from None
    scene = load_typed_text(
        ValveSceneConfig,
        cfg["scene_yaml"],
        f"{path}: config.scene_yaml",
        what="valve scene",
        error=ManifestError,
    )
    try:
        check_scene(scene)
    except SceneError as e:
        raise ManifestError(f"{path}: config.scene_yaml: {e}") from None
    # Where the rerun writes, and how fast it runs, are this command line's.
    config.output = OutputConfig(use_cache=config.output.use_cache)
    config.run.parallel_sides = None
    config.record = RecordConfig()
    config = apply_options(config, {k: v for k, v in given.items() if k in _RERUN_OWN_OPTIONS})
    config.trials = len(trial_params)
    return config, scene, trial_params


def resolve_config(args: argparse.Namespace):
    """``(config, scene, trial_params)`` of the command line: ``--from-manifest``'s
    recording, or ``--config FILE`` (default: the defaults) with the options given laid
    over it; ``scene`` and ``trial_params`` are ``None`` unless a manifest recorded them.

    Raises:
        InputError: a bad file or field (one line naming the config path).
    """
    given = {dest: getattr(args, dest) for dest in OPTIONS if hasattr(args, dest)}
    if args.from_manifest is not None:
        return _from_manifest(args.from_manifest, given)
    base = ValveExperimentConfig() if args.config is None else load_config_file(args.config)
    return apply_options(base, given), None, None


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    config, scene, trial_params = resolve_config(args)
    # Everything is checked before anything is written or fitted.
    scene, robots = load_experiment(config, scene)
    if args.print_config:
        sys.stdout.write(dump_config(config))
        return EXIT_OK
    # No lerobot, or a dataset to append to with other features: before anything is
    # fitted or written.
    check_recording(config, scene, robots, config.output.out or None)
    # The plan is checked before the trials' parameters are drawn (a list of --trials
    # entries) and before anything is written.
    n_trials = config.trials if trial_params is None else len(trial_params)
    methods = len(config.methods)
    plan = valve_trials.trials_plan(
        f"--trials {n_trials} x {methods} method(s)",
        n_trials * methods,
        config.scene.valves or len(scene.local.valves),
        limit=valve_trials.VALVE_LIMIT_SIMULATED_S,
        why=valve_trials.VALVE_LIMIT_WHY,
    )
    check_plan(plan, no_limits=args.no_limits)
    if trial_params is None:
        trial_params = valve_trials.sample_trials(config.trials, config.seed)
    out = prepare_out_dir(
        Path(config.output.out) if config.output.out else None,
        config.output.force,
        command="valve",
    )
    config.output.out = str(out)
    manifest = Manifest(out, "valve", args)
    manifest.record(
        config={
            # The experiment exactly as run, for --from-manifest (YAML keeps every float).
            "experiment_yaml": dump_config(config),
            "experiment": dataclasses.asdict(config),
            "scene": dataclasses.asdict(scene),
            # The scene exactly as loaded.
            "scene_yaml": yaml_dump_typed(scene),
            "trials": [dataclasses.asdict(t) for t in trial_params],
        },
        seeds={
            "trials": config.seed,
            "trial_perturbations": [t.seed for t in trial_params],
            "nn_training": config.fit.nn.seed,
        },
    )
    print(
        f"valve experiment: scene {scene.name!r}, robots {robots['local'].name} (local) / "
        f"{robots['remote'].name} (remote), methods {config.methods}, {len(trial_params)} "
        f"trial(s), seed {config.seed} -> {out}"
    )
    announce(plan)
    # The handlers stay while the outputs are written: a second Ctrl-C exits at once.
    with interrupt.graceful_signals("valve"):
        status = "crashed"
        try:
            summary = run_experiment(
                config, scene=scene, robots=robots, trial_params=trial_params, progress=True
            )
            stopped = interrupt.requested()
            status = "interrupted" if stopped else "complete"
        except RobotInterfaceError as e:  # a robot over LCM: stops the whole experiment
            status = "robot interface error"
            print(f"\nerror: {e}", file=sys.stderr)
            return 2 if e.at_start else 1
        finally:
            manifest.finish(status)
        _report(summary, out)
    return trials_exit_status(summary, stopped)


def _report(summary: dict, out: Path) -> None:
    print()
    if summary["methods"]:
        print(format_table(summary))
    report_trials(summary, out)
