"""``drake-teleop valve``: the valve-turning experiment (paper Section VII, Table II)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from drake_teleop.cli._link import (
    add_link_arguments,
    link_configs,
)
from drake_teleop.cli._options import (
    non_negative_int,
    positive_int,
)
from drake_teleop.cli._output import prepare_out_dir
from drake_teleop.cli._robots import (
    add_robot_arguments,
    load_side_robots,
)
from drake_teleop.common.errors import (
    EXIT_FAILED_TRIALS,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_STATUS_HELP,
    InputError,
)
from drake_teleop.hardware.options import (
    add_interface_arguments,
    interfaces_from_args,
)

HELP = "valve-turning experiment: iterative vs NN vs direct mapping (paper Table II, Fig. 6)"

EPILOG = (
    "Every run folder gets manifest.json (command line, options, the scene as loaded, each "
    "trial's parameters, seeds, versions, git commit, machine, start/end time); "
    "--from-manifest reruns it. "
    + EXIT_STATUS_HELP
    + "; 1 a robot over LCM stopped mid-run (2 if it never started)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--method",
        default="all",
        choices=["iterative", "nn", "direct", "all"],
        help="which mapping to run (default: all three)",
    )
    parser.add_argument(
        "--trials",
        type=positive_int,
        default=2,
        help="trials per method; each draws valve-pose, operator and friction "
        "variations from the seed (default: 2)",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of the trials (default: 0)"
    )
    parser.add_argument(
        "--scene",
        default="default",
        help="shipped scene name (default, large, viapoint, moving, moving_local) or a YAML file",
    )
    parser.add_argument(
        "--valves",
        type=positive_int,
        default=None,
        help="turn only the first N valves (default: all)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh folder under runs/)"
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
        default=100.0,
        help="rate at which the mappings are evaluated and the references held "
        "(default: 100, the paper's; 1000 evaluates them every 1 ms control tick)",
    )
    parser.add_argument(
        "--eval-latency",
        default="none",
        help="none (evaluation takes no simulated time, default), measured (each "
        "evaluation's wall-clock time) or a latency in ms: a mapped reference arrives only "
        "that long after its evaluation started, the next evaluation starts only then",
    )
    parser.add_argument(
        "--operator",
        default="ideal",
        choices=["ideal", "camera"],
        help="ideal: the scripted operator that knows its targets (default); camera: one "
        "that aims by noisy looks (the remote side through a 150 ms video for direct)",
    )
    parser.add_argument(
        "--perception-scale",
        type=float,
        default=1.0,
        help="with --operator camera: factor on its perception errors (default: 1)",
    )
    parser.add_argument(
        "--local-joint-damping",
        type=float,
        default=1.0,
        metavar="NMS_PER_RAD",
        help="the local robot's joint damping, standing in for a real Panda's joint "
        "friction (default: 1 Nm s/rad; 0 is the paper's control law exactly)",
    )
    parser.add_argument(
        "--local-posture-stiffness",
        type=float,
        default=2.0,
        metavar="NM_PER_RAD",
        help="the local robot's null-space posture spring toward its start posture "
        "(default: 2 Nm/rad; 0 turns it off, as in the paper's law)",
    )
    parser.add_argument(
        "--contact-approximation",
        choices=["sap", "tamsi", "lagged", "similar"],  # valve_run_config.CONTACT_APPROXIMATIONS
        default="sap",
        help="the plants' discrete contact solver (default: sap, every reported result; "
        "tamsi is ~30%% faster and changes the contact forces, see BENCHMARKS.md)",
    )
    parser.add_argument(
        "--parallel-sides",
        action="store_true",
        help="simulate each side in its own process, the two in lockstep at the reference "
        "samples: the same results in less wall time on two free cores (simulated robots, "
        "the ideal operator, no --meshcat, no moving blocks)",
    )
    add_interface_arguments(parser)
    add_robot_arguments(parser, default="panda")
    add_link_arguments(parser)
    parser.add_argument(
        "--from-manifest",
        type=Path,
        default=None,
        metavar="MANIFEST",
        help="rerun the run a manifest.json describes (its scene as loaded, its trials and "
        "its options; only --out, --force, --no-plots, --meshcat and --parallel-sides of "
        "this command line apply)",
    )


#: Options a rerun takes from the current command line, not from the manifest.
_RERUN_OWN_OPTIONS = ("out", "force", "no_plots", "meshcat", "from_manifest", "parallel_sides")


def _from_manifest(args: argparse.Namespace):
    """``(args, scene, trial_params)`` recorded in ``args.from_manifest``."""
    from pydrake.common.yaml import yaml_load_typed

    from drake_teleop.common.manifest import (
        ManifestError,
        load_manifest,
    )
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trials as valve_trials

    path = args.from_manifest
    data = load_manifest(path, "valve")
    cfg = data["config"]
    try:
        scene = yaml_load_typed(schema=valve_scene.ValveSceneConfig, data=cfg["scene_yaml"])
        trial_params = [valve_trials.TrialParams(**t) for t in cfg["trials"]]
    except (KeyError, TypeError, RuntimeError) as e:
        raise ManifestError(f"{path}: config.scene_yaml / config.trials unreadable: {e}") from None
    try:
        valve_scene.check_scene(scene)
    except valve_scene.SceneError as e:
        raise ManifestError(f"{path}: config.scene_yaml: {e}") from None
    options = {k: v for k, v in data["options"].items() if k not in _RERUN_OWN_OPTIONS}
    unknown = sorted(set(options) - set(vars(args)))
    if unknown:
        raise ManifestError(f"{path}: options {unknown} are not options of this drake-teleop valve")
    merged = argparse.Namespace(**{**vars(args), **options})
    merged.trials = len(trial_params)
    return merged, scene, trial_params


def _interfaces(args: argparse.Namespace):
    interfaces = interfaces_from_args(args)
    try:
        interfaces.validate()
    except ValueError as e:
        raise InputError(str(e)) from None
    if interfaces.any_lcm and not interfaces.fake_driver:
        raise InputError(
            "valve on a robot over LCM needs --fake-driver: a real valve's angle is "
            "not measured here (use `drake-teleop bilateral` with real robots)"
        )
    if interfaces.fake_driver and not interfaces.any_lcm:
        raise InputError("--fake-driver needs --local lcm or --remote lcm")
    return interfaces


def experiment_options(args: argparse.Namespace) -> dict:
    """The keyword arguments of ``run_experiment`` that this command's options set, beyond
    the scene, methods, trials, seed, output folder, viewer, plots and robot interfaces.

    ``drake-teleop sweep`` builds every trial through this function from the same options,
    so an option added here is sweepable by its long name (dashes as underscores).
    """
    channel, feedback = _link(args)
    return {
        "valves": None if args.valves is None else list(range(args.valves)),
        "use_cache": not args.no_cache,
        "channel": channel,
        "feedback": feedback,
        "robots": _robots(args, _interfaces(args)),
        "options": _run_options(args),
    }


def _link(args: argparse.Namespace):
    """``(ChannelConfig, FeedbackConfig)`` of the network options (one-line errors)."""
    try:
        return link_configs(args)
    except ValueError as e:
        raise InputError(str(e)) from None


def check_options(args: argparse.Namespace) -> None:
    """The checks of this command's options that need no scene and start nothing
    (``drake-teleop sweep`` runs them for every grid point before any trial).

    Raises:
        InputError: one line naming the option.
    """
    interfaces = _interfaces(args)
    _link(args)
    _check_operator(_run_options(args), interfaces)
    _robots(args, interfaces)


def _check_operator(options, interfaces) -> None:
    if options.operator == "camera" and interfaces.any_lcm:
        raise InputError(
            "--operator camera drives a simulated operator; not with --local/--remote lcm"
        )
    if options.parallel_sides and (options.operator == "camera" or interfaces.any_lcm):
        raise InputError(
            "--parallel-sides needs simulated robots and the ideal operator (the camera "
            "operator and robots over LCM read both sides at every step)"
        )


def _robots(args: argparse.Namespace, interfaces) -> dict:
    """The two sides' robots (``--local-robot`` / ``--remote-robot``), checked for the valve
    task (a gripper) and for the interface (a side over LCM is a Panda)."""
    from drake_teleop.robots.panda import PANDA_ARM_JOINTS

    robots = load_side_robots(args)
    for side, robot in robots.items():
        if robot.gripper == "none":
            raise InputError(
                f"--{side}-robot: the valve task needs a gripper; robot {robot.name!r} has none"
            )
        if getattr(interfaces, side) == "lcm" and tuple(robot.arm_joints) != PANDA_ARM_JOINTS:
            raise InputError(
                f"--{side}-robot {robot.name}: a side over LCM speaks Drake's Franka driver "
                "messages; only a Panda can be there"
            )
    return robots


def _run_options(args: argparse.Namespace):
    """The issue-14 options as :class:`ValveRunOptions` (one-line errors)."""
    from drake_teleop.tasks.valve.run_options import ValveRunOptions

    options = ValveRunOptions(
        reference_rate_hz=getattr(args, "reference_rate_hz", 100.0),
        eval_latency=getattr(args, "eval_latency", "none"),
        operator=getattr(args, "operator", "ideal"),
        local_joint_damping=getattr(args, "local_joint_damping", 1.0),
        local_nullspace_stiffness=getattr(args, "local_posture_stiffness", 2.0),
        contact_approximation=getattr(args, "contact_approximation", "sap"),
        parallel_sides=getattr(args, "parallel_sides", False),
    )
    options.camera.error_scale = getattr(args, "perception_scale", 1.0)
    try:
        options.validate()
    except ValueError as e:
        msg = str(e).replace("camera operator error_scale", "--perception-scale")
        msg = msg.replace("local_joint_damping", "--local-joint-damping")
        msg = msg.replace("local_nullspace_stiffness", "--local-posture-stiffness")
        raise InputError(msg) from None
    return options


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import dataclasses

    from pydrake.common.yaml import yaml_dump_typed

    from drake_teleop.common import interrupt
    from drake_teleop.common.manifest import Manifest
    from drake_teleop.tasks.valve import fits as valve_mappings
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trials as valve_trials
    from drake_teleop.tasks.valve.experiment import run_experiment

    if args.from_manifest is not None:
        args, scene, trial_params = _from_manifest(args)
    interfaces = _interfaces(args)
    check_options(args)
    if args.from_manifest is None:
        scene = valve_scene.load_scene(args.scene)
        trial_params = valve_trials.sample_trials(args.trials, args.seed)
    run_options = experiment_options(args)
    robots = run_options["robots"]
    valve_scene.check_scene(scene, robots)  # against each side's robot's workspace
    n_valves = len(scene.local.valves)
    if args.valves is not None and not 1 <= args.valves <= n_valves:
        raise InputError(f"--valves must be in 1..{n_valves} (the scene has {n_valves} valves)")
    methods = list(valve_mappings.METHODS) if args.method == "all" else [args.method]
    if args.parallel_sides and (args.meshcat or (scene.events and methods != ["direct"])):
        raise InputError(
            "--parallel-sides: not with --meshcat, nor on a scene whose blocks move (the "
            "online re-fit watches both sides)"
        )
    out = prepare_out_dir(args.out, args.force, command="valve")
    manifest = Manifest(out, "valve", args)
    manifest.record(
        config={
            "scene": dataclasses.asdict(scene),
            # The scene exactly as loaded, for --from-manifest (YAML keeps every float).
            "scene_yaml": yaml_dump_typed(scene),
            "methods": methods,
            "trials": [dataclasses.asdict(t) for t in trial_params],
            "fit_settings": {
                "iterative": valve_mappings.ITERATIVE_SETTINGS,
                "nn": valve_mappings.NN_SETTINGS,
                # The online re-fit's NN fine-tune (scenes with events).
                "nn_refit": valve_mappings.NN_REFIT_SETTINGS,
            },
        },
        seeds={
            "trials": args.seed,
            "trial_perturbations": [t.seed for t in trial_params],
            "nn_training": valve_mappings.NN_SETTINGS["seed"],
        },
    )
    print(
        f"valve experiment: scene {scene.name!r}, robots {robots['local'].name} (local) / "
        f"{robots['remote'].name} (remote), methods {methods}, {len(trial_params)} "
        f"trial(s), seed {args.seed} -> {out}"
    )
    from drake_teleop.teleop.bilateral import RobotInterfaceError

    # The handlers stay while the outputs are written: a second Ctrl-C exits at once.
    with interrupt.graceful_signals("valve"):
        status = "crashed"
        try:
            summary = run_experiment(
                scene,
                methods,
                trials=len(trial_params),
                seed=args.seed,
                out=out,
                meshcat=args.meshcat,
                plots=not args.no_plots,
                progress=True,
                trial_params=trial_params,
                interfaces=interfaces if interfaces.any_lcm else None,
                **run_options,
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
    counts = summary["trial_counts"]
    if stopped:
        return EXIT_INTERRUPTED
    return EXIT_FAILED_TRIALS if counts["failed"] else EXIT_OK


def _report(summary: dict, out: Path) -> None:
    from drake_teleop.tasks.valve.metrics import format_table

    print()
    if summary["methods"]:
        print(format_table(summary))
    for r in summary["trials"]:
        if r["status"] == "failed":
            print(f"{r['method']} trial {r['trial_index']} failed: {r['error']}", file=sys.stderr)
    c = summary["trial_counts"]
    print(
        f"\nwrote {out / 'summary.json'}: {c['ok']} trial(s) ok, {c['failed']} failed, "
        f"{c['interrupted']} interrupted, {c['not_run']} not run"
    )
