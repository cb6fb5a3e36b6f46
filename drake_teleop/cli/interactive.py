"""``drake-teleop interactive``: drive the local robot from the browser, paced to real time,
in a valve scene (``--scene``) or a task (``--task``: a valve task's scene, or a
pick-and-place task's objects, judged by its success predicates at the end)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from drake_teleop.cli.bilateral import duration_plan
from drake_teleop.cli.options.output import prepare_out_dir
from drake_teleop.cli.options.record import add_record_arguments, record_config_from_args
from drake_teleop.cli.options.values import add_no_limits_argument
from drake_teleop.common import interrupt
from drake_teleop.common.errors import EXIT_INTERRUPTED, EXIT_OK
from drake_teleop.common.manifest import Manifest
from drake_teleop.common.plan import announce, check_plan
from drake_teleop.interactive.episode import check_session_recording, make_session_recording
from drake_teleop.interactive.pick_session import build_pick_session
from drake_teleop.interactive.session import build_session, run_session
from drake_teleop.tasks.runner_choice import task_runner
from drake_teleop.tasks.schema import load_task, task_path
from drake_teleop.tasks.schema.config import TaskError
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve.scene.config import SceneError

EPILOG = (
    "exit status: 0 the session ended (Stop button or --duration); 2 bad input (one line "
    "names the option); 130 ended by Ctrl-C or SIGTERM (its outputs are written, "
    'summary.json says "complete": false and which signal; a second one exits at once)'
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--method",
        default="iterative",
        choices=["iterative", "nn", "direct"],
        help="the mapping from the local to the remote world (default: iterative)",
    )
    parser.add_argument(
        "--task",
        default=None,
        help="the task to drive: a shipped task's name (valve, valve_large, pick_place, "
        "peg_in_hole, ...) or a task file; a valve task's scene is the same as --scene "
        "TASK, a pick-and-place task's objects are in both worlds and its success "
        "predicates judged at the end (summary.json's task)",
    )
    parser.add_argument(
        "--scene",
        default=None,
        help="shipped valve scene name (default, large) or a YAML file (default: default)",
    )
    parser.add_argument(
        "--port",
        type=int,
        default=None,
        help="Meshcat's port (default: the first free one from 7000; 0: any free port)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="stop after this many simulated seconds (default: run until the page's Stop "
        "button or Ctrl-C)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh folder under runs/)"
    )
    parser.add_argument(
        "--force", action="store_true", help="allow writing into an existing non-empty --out folder"
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=25.0,
        help="frames per second the page is sent (default: 25; lower it for a slow machine "
        "or a remote browser)",
    )
    parser.add_argument(
        "--no-wait",
        action="store_true",
        help="start simulating at once instead of when a browser opens the page",
    )
    parser.add_argument(
        "--no-cache", action="store_true", help="train the NN mapping even if a cached one exists"
    )
    add_record_arguments(parser, what="the session", record_to=True)
    add_no_limits_argument(parser)


def _fail(message: str) -> int:
    print(f"drake-teleop interactive: {message}", file=sys.stderr)
    return 2


def _what(args: argparse.Namespace):
    """What the session drives: ``(scene, None, None)`` for a valve scene (``--scene``'s,
    or a valve task's), ``(None, task, path)`` for a pick-and-place task.

    Raises:
        TaskError: both options, an unknown or bad task, a task neither runner takes.
        SceneError: an unknown or bad scene.
    """
    if args.task is None:
        if args.scene is None:
            args.scene = "default"
        return valve_scene.load_scene(args.scene), None, None
    if args.scene is not None:
        raise TaskError("--task and --scene both given: give one (--task TASK drives its scene)")
    path = task_path(args.task)
    task = load_task(path)
    try:
        runner = task_runner(task)
    except TaskError as e:
        raise TaskError(f"--task {args.task}: {e}") from None
    if runner == "pick":
        return None, task, path
    return valve_scene.load_scene(path), None, None


def run(args: argparse.Namespace) -> int:
    if args.duration is not None and not args.duration > 0:
        return _fail(f"--duration must be a positive number of seconds, got {args.duration}")
    if not 1 <= args.fps <= 64:
        return _fail(f"--fps must be in 1..64, got {args.fps}")
    if args.port is not None and args.port != 0 and not 1024 <= args.port <= 65535:
        return _fail(f"--port must be 0 or in 1024..65535, got {args.port}")
    plan = None
    if args.duration is not None:
        # The same loop as bilateral's, its logs as large, paced to real time.
        plan = duration_plan("--duration", args.duration, wall_s_per_s=1.0, rate="at real time")
        check_plan(plan, no_limits=args.no_limits)
    # Bad recording options raise InputError (one line, exit 2) before anything runs.
    record = record_config_from_args(args)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        scene, task, task_file = _what(args)
    except (SceneError, TaskError) as e:
        return _fail(str(e))
    if task is not None and record.active:
        return _fail(
            f"--record: {task.name!r} is a pick-and-place task; a session records a valve "
            "scene only"
        )
    if record.active:
        # lerobot, the target folder and an existing dataset's features, before the fit.
        check_session_recording(record, scene, args.out)
    out = prepare_out_dir(args.out, args.force, command="interactive")
    recording = make_session_recording(record, scene, out) if record.active else None
    if plan is not None:
        announce(plan)
    from pydrake.common.yaml import yaml_dump_typed

    manifest = Manifest(out, "interactive", args)
    if task is None:
        manifest.record(config={"scene_yaml": yaml_dump_typed(scene)})
    else:
        manifest.record(config={"task_file": str(task_file), "task_yaml": yaml_dump_typed(task)})

    from pydrake.geometry import Meshcat

    try:
        meshcat = Meshcat(args.port)
    except RuntimeError as e:
        return _fail(f"cannot serve Meshcat on port {args.port}: {e}")
    print(f"Meshcat: {meshcat.web_url()}", flush=True)
    what = f"scene {scene.name!r}" if task is None else f"pick-and-place task {task.name!r}"
    print(
        f"interactive: {what}, method {args.method!r} -> {out}; fitting and building...",
        flush=True,
    )
    # SIGINT and SIGTERM (e.g. from a process manager) set a flag that the NN training and
    # the session's loop read: the session ends and its outputs are written, marked
    # incomplete; the handlers stay while they are written (a second signal exits at once).
    with interrupt.graceful_signals("interactive"):
        if task is None:
            session = build_session(
                scene,
                args.method,
                meshcat,
                use_cache=not args.no_cache,
                fps=args.fps,
                recording=recording,
            )
        else:
            session = build_pick_session(
                task, args.method, meshcat, base=task_file.parent, fps=args.fps
            )
        how = f"for {args.duration:g} simulated s" if args.duration else "until Stop or Ctrl-C"
        if not args.no_wait and not interrupt.requested():
            print(f"waiting for a browser to open {meshcat.web_url()} ...", flush=True)
        summary = run_session(
            session,
            out=out,
            duration=args.duration,
            wait_for_page=not args.no_wait,
            on_start=lambda: print(
                f"simulating at real time {how} (page: {meshcat.web_url()})", flush=True
            ),
        )
        stopped = not summary["complete"]
        manifest.finish("interrupted" if stopped else f"stopped ({summary['stop_reason']})")
    d = summary["duration"]
    rtf = d["real_time_factor"]
    print(
        f"stopped ({summary['stop_reason']}) after {d['sim_time_s']:.1f} simulated s"
        + (f" ({rtf:.2f}x real time)" if rtf is not None else "")
    )
    if "task" in summary:
        t = summary["task"]
        err = t["placement_error_m"]
        print(
            f"task {t['name']!r}: {'success' if t['success'] else 'not done'} "
            f"({sum(c['ok'] for c in t['checks'])} of {len(t['checks'])} predicates met"
            + ("" if err is None else f"; remote placement error {err * 1e3:.1f} mm")
            + ")"
        )
    print(f"wrote {out / 'summary.json'}, {out / 'logs'}, {out}/replay_{args.method}.html")
    if recording is not None:
        index = summary["recording"]["episode_index"]
        print(
            f"recorded episode {index} into {recording.root}"
            if index is not None
            else f"recorded no episode (nothing simulated); {recording.root}"
        )
    return EXIT_INTERRUPTED if stopped else EXIT_OK
