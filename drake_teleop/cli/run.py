"""``drake-teleop run TASK``: one command for every task file.

TASK is a shipped task's name (``drake_teleop/tasks/files/``) or a task file. A task of the
valve kind (one block with valves on each side, the valve plan:
:func:`~drake_teleop.tasks.valve.scene.task_scene.scene_from_task`) runs through the valve
experiment exactly as ``drake-teleop valve --scene TASK`` does, every option of ``valve``
passed through; any other task through the pick-and-place runner
(:func:`~drake_teleop.tasks.pick.trials.run_task_trials`), which takes ``--method``,
``--trials``, ``--seed``, ``--out``, ``--force``, ``--no-plots``, ``--no-limits``,
``--no-cache`` and the recording options (``--record``, ``--record-to``,
``--record-rate-hz``, ``--cameras``: :mod:`drake_teleop.tasks.pick.record`) and refuses the
valve experiment's other options in one line.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed

from drake_teleop.cli import valve as valve_cli
from drake_teleop.cli.options.output import prepare_out_dir, report_trials, trials_exit_status
from drake_teleop.cli.options.record import record_config_from_args
from drake_teleop.common import interrupt
from drake_teleop.common.errors import (
    EXIT_STATUS_HELP,
    InputError,
)
from drake_teleop.common.manifest import Manifest
from drake_teleop.common.plan import announce, check_plan
from drake_teleop.tasks.pick.record import check_recording, make_recording
from drake_teleop.tasks.pick.trials import (
    METHODS,
    format_task_table,
    run_task_trials,
    sample_task_trials,
    trials_plan,
)
from drake_teleop.tasks.runner_choice import task_runner
from drake_teleop.tasks.schema import load_task, task_path
from drake_teleop.tasks.schema.config import TaskError

HELP = "run a task (valve, pick_place, peg_in_hole or a task file) with each mapping method"

EPILOG = (
    "A valve task (valve, valve_large, valve_viapoint, valve_moving, valve_moving_local, or "
    "a task file of that kind) runs through the valve experiment, the same run as "
    "drake-teleop valve --scene TASK with the same options; any other task through the "
    "pick-and-place runner (ideal scripted operator; --method, --trials, --seed, --out, "
    "--force, --no-plots, --no-limits, --no-cache, and --record, --record-to, --record-rate-hz, "
    "--cameras: one LeRobot episode per trial, its state the robots', its environment "
    "state the free objects' true poses on both sides). Either writes summary.json (per "
    "method success_rate, duration_s, interaction_force_n and remote_valve_angles_deg or "
    "placement_error_m) and manifest.json. " + EXIT_STATUS_HELP
)

#: The options the pick-and-place runner takes (argparse dests); the others are the valve
#: experiment's.
PICK_OPTIONS = (
    "task",
    "method",
    "trials",
    "seed",
    "out",
    "force",
    "no_plots",
    "no_limits",
    "no_cache",
    "record",
    "record_to",
    "record_rate_hz",
    "cameras",
)

#: Trials per method when ``--trials`` is not given (the valve experiment's default too).
DEFAULT_TRIALS = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "task",
        metavar="TASK",
        help="a shipped task's name (valve, valve_large, pick_place, peg_in_hole, ...) or a "
        "task file",
    )
    valve_cli.add_arguments(parser)
    helps = {
        # The task is TASK; a rerun from a manifest is valve's (its manifests say valve).
        "scene": argparse.SUPPRESS,
        "from_manifest": argparse.SUPPRESS,
        "trials": "trials per method; each draws pose and operator variations from the seed "
        f"(default: {DEFAULT_TRIALS}; a pick-and-place task's trial 0 is the task as written)",
        "valves": "valve tasks: turn only the first N valves (default: all)",
        "no_plots": "skip the PNG figures (valve tasks; the pick-and-place runner draws none)",
    }
    for action in parser._actions:  # argparse's list: the help texts of valve's options
        if action.dest in helps:
            action.help = helps[action.dest]


def _valve_only_given(args: argparse.Namespace) -> list[str]:
    """The valve experiment's options given on the command line (not in
    :data:`PICK_OPTIONS`), as their flags."""
    parser = argparse.ArgumentParser(add_help=False)
    add_arguments(parser)
    given = []
    for action in parser._actions:
        if action.dest in PICK_OPTIONS or not action.option_strings:
            continue
        value = getattr(args, action.dest, argparse.SUPPRESS)
        if value is not argparse.SUPPRESS and value != action.default:
            given.append(action.option_strings[0])
    return given


def _load(name: str):
    """``(task, path, valve_kind)`` of TASK, checked; ``valve_kind`` says whether the valve
    runner takes it.

    Raises:
        InputError: an unknown name, a bad task file, or a task neither runner can run
            (one line).
    """
    path = task_path(name)
    task = load_task(path)
    try:
        runner = task_runner(task)
    except TaskError as e:
        raise TaskError(f"{path}: {e}") from None
    return task, path, runner == "valve"


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if hasattr(args, "scene"):
        raise InputError("--scene: drake-teleop run takes the task as TASK (run TASK ...)")
    if args.from_manifest is not None:
        raise InputError(
            "--from-manifest: a run's manifest is rerun by the command it names "
            "(drake-teleop valve --from-manifest for a valve task)"
        )
    task, path, valve_kind = _load(args.task)
    if valve_kind:
        # The valve experiment's own command, TASK as its scene: the same run to the bit.
        args.scene = args.task
        return valve_cli.run(args)
    given = _valve_only_given(args)
    if given:
        raise InputError(
            f"{', '.join(given)}: {task.name!r} is a pick-and-place task, whose runner takes "
            "only --method, --trials, --seed, --out, --force, --no-plots, --no-limits, "
            "--no-cache, --record, --record-to, --record-rate-hz and --cameras (the others "
            "are the valve experiment's)"
        )
    return _run_pick(args, task, path)


def _record_config(args: argparse.Namespace):
    """The :class:`~drake_teleop.recording.recording_config.RecordConfig` of the recording
    options given (their defaults where not: ``valve``'s options default to its config).

    Raises:
        RecordOptionError: a bad rate, or ``--record-rate-hz`` / ``--cameras`` without
            ``--record`` or ``--record-to``.
    """
    return record_config_from_args(
        argparse.Namespace(
            record=getattr(args, "record", False),
            record_to=getattr(args, "record_to", None),
            record_rate_hz=getattr(args, "record_rate_hz", None),
            cameras=getattr(args, "cameras", None),
        )
    )


def _run_pick(args: argparse.Namespace, task, path: Path) -> int:
    method = getattr(args, "method", "all")
    methods = list(METHODS) if method == "all" else [method]
    n_trials = getattr(args, "trials", DEFAULT_TRIALS)
    seed = getattr(args, "seed", 0)
    # Everything is checked before anything is written or fitted.
    plan = trials_plan(
        task, f"--trials {n_trials} x {len(methods)} method(s)", n_trials * len(methods),
        base=path.parent,
    )  # fmt: skip
    check_plan(plan, no_limits=args.no_limits)
    record = _record_config(args)
    out = getattr(args, "out", None)
    # No lerobot, or a dataset to append to with other features: before anything is
    # written or fitted.
    check_recording(record, task, out)
    out = prepare_out_dir(
        None if out is None else Path(out), getattr(args, "force", False), command="run"
    )
    recording = make_recording(record, task, out)
    trial_params = sample_task_trials(n_trials, seed)
    manifest = Manifest(out, "run", args)
    manifest.record(
        config={
            "task_file": str(path),
            # The task exactly as loaded.
            "task_yaml": yaml_dump_typed(task),
            "methods": methods,
            "trials": [dataclasses.asdict(t) for t in trial_params],
            "record": dataclasses.asdict(record),
        },
        seeds={"trials": seed, "trial_perturbations": [t.seed for t in trial_params]},
    )
    print(
        f"task {task.name!r} ({path}): pick-and-place runner, ideal scripted operator, "
        f"methods {methods}, {n_trials} trial(s), seed {seed} -> {out}",
        flush=True,
    )
    announce(plan)
    with interrupt.graceful_signals("run"):
        with manifest.on_error():
            summary = run_task_trials(
                task, methods, trial_params, out,
                base=path.parent, task_file=str(path), seed=seed, recording=recording,
                cache_dir=False if getattr(args, "no_cache", False) else None,
            )  # fmt: skip
        stopped = interrupt.requested()
        manifest.finish("interrupted" if stopped else "complete")
    print()
    if summary["methods"]:
        print(f"task {task.name!r}, {n_trials} trial(s) per method, ideal scripted operator")
        print(format_task_table(summary))
    report_trials(summary, out)
    if recording is not None:
        episodes = [r for rows in summary["trial_metrics"].values() for r in rows]
        saved = sum(r.get("episode_index") is not None for r in episodes)
        print(f"recorded {saved} episode(s) into {recording.root}")
    return trials_exit_status(summary, stopped)
