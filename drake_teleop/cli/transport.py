"""``drake-teleop transport DATASET --layouts N``: move a recorded valve episode to new
layouts of the valve block, through a fitted mapping or the rigid per-segment baseline,
execute each in physics (in this process, or on a Dask cluster's workers) and write
``summary.json`` and a dataset of the transported episodes; a rerun into the same
``--out`` resumes."""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
from pathlib import Path

from drake_teleop.cli.options.values import non_negative_int, positive_int
from drake_teleop.common import interrupt
from drake_teleop.common.errors import EXIT_INTERRUPTED
from drake_teleop.recording.dataset import INSTALL_HINT
from drake_teleop.tasks.valve.episodes.transport.layouts import Layout
from drake_teleop.tasks.valve.episodes.transport.run import TransportOptions, run_transport
from drake_teleop.tasks.valve.episodes.transport.source import BASELINES, METHODS, TransportError

EPILOG = (
    "Valve task only. Each layout moves the remote valve block (position and yaw, within "
    "the remote robot's comfortable workspace); each method's transported hand path drives "
    "a direct-mapping bilateral run whose remote robot turns the new layout's valves. "
    "Success: every task valve turned >= 85 deg. Writes OUT/summary.json (per method and "
    "baseline: success rate, layouts tried, failures by cause, largest end-effector "
    "acceleration) and OUT/dataset (one episode per run, failed ones flagged). Rerunning "
    "into the same --out resumes: the runs it holds (same source episode, layout and method) "
    "are not run again, the missing ones are appended; other sampler options (--seed, the "
    "ranges, the jitters, --interp-s) are refused unless --force replaces the folder's "
    "transport. exit status: 0 done; 2 bad input (one line; nothing ran); 130 stopped by "
    'Ctrl-C or SIGTERM (the runs so far are kept, summary.json says "complete": false; the '
    "same command resumes)"
)


def _layout(text: str) -> Layout:
    try:
        x, y, z, yaw = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected X,Y,Z,YAW_DEG (the remote block's centre in m and its yaw), got {text!r}"
        ) from None
    return Layout(xyz=[x, y, z], yaw_deg=yaw)


def _non_negative_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", type=Path, metavar="DATASET", help="a recorded valve dataset")
    parser.add_argument(
        "--layouts",
        type=non_negative_int,
        required=True,
        metavar="N",
        help="how many new layouts to sample per episode",
    )
    parser.add_argument("--seed", type=int, default=0, help="the layout sampler's seed (0)")
    parser.add_argument(
        "--method",
        action="append",
        choices=METHODS,
        help="a mapping to transport with (repeatable; default iterative, none with "
        "--baseline alone)",
    )
    parser.add_argument(
        "--baseline",
        action="append",
        choices=BASELINES,
        help="rigid: MimicGen-style per-segment rigid transforms (repeatable)",
    )
    parser.add_argument(
        "--episode",
        type=non_negative_int,
        action="append",
        metavar="K",
        help="a source episode (repeatable; default 0)",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("runs/transport"), help="output folder (runs/transport)"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace the transport in --out (its summary.json and dataset/) rather than resume it",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        metavar="W",
        help="run on a local Dask cluster of W worker processes (default 1: one run after "
        "the other in this process; ignored with --address)",
    )
    parser.add_argument(
        "--address",
        default=None,
        metavar="HOST:PORT",
        help="run on an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 (its workers need "
        "the package, not the dataset: this process reads it and writes --out)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--interp-s",
        type=_non_negative_float,
        default=0.25,
        metavar="S",
        help="the rigid baseline's interpolation between segments (s; default 0.25)",
    )
    parser.add_argument(
        "--xy-range",
        type=_non_negative_float,
        default=0.08,
        metavar="M",
        help="layouts move the block by up to this in x and y (m; default 0.08)",
    )
    parser.add_argument(
        "--yaw-range-deg",
        type=_non_negative_float,
        default=25.0,
        metavar="D",
        help="and turn it by up to this about the vertical (degrees; default 25)",
    )
    parser.add_argument(
        "--valve-jitter",
        type=_non_negative_float,
        default=0.0,
        metavar="M",
        help="also move each valve on the block by up to this in the block's x and y (m; "
        "default 0: the valves move with the block as one)",
    )
    parser.add_argument(
        "--handle-jitter-deg",
        type=_non_negative_float,
        default=0.0,
        metavar="D",
        help="and turn each valve's handle zero by up to this (degrees; default 0)",
    )
    parser.add_argument(
        "--layout",
        type=_layout,
        action="append",
        default=[],
        metavar="X,Y,Z,YAW",
        help="a layout given explicitly (the remote block's centre and yaw), after the "
        "sampled ones (repeatable)",
    )


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    baselines = list(dict.fromkeys(args.baseline or []))
    methods = list(dict.fromkeys(args.method or ([] if baselines else ["iterative"])))
    if args.layouts == 0 and not args.layout:
        raise TransportError("--layouts 0 and no --layout: nothing to transport to")
    if not args.dataset.is_dir():
        raise TransportError(f"DATASET {args.dataset}: no such folder")
    if importlib.util.find_spec("lerobot") is None:
        raise TransportError(
            f"transport reads and writes LeRobot datasets: it needs the lerobot package; "
            f"install it with {INSTALL_HINT}"
        )
    opts = TransportOptions(
        episodes=list(dict.fromkeys(args.episode or [0])),
        layouts=args.layouts,
        seed=args.seed,
        methods=methods,
        baselines=baselines,
        interp_s=args.interp_s,
        xy_range_m=args.xy_range,
        yaw_range_deg=args.yaw_range_deg,
        valve_jitter_m=args.valve_jitter,
        handle_jitter_deg=args.handle_jitter_deg,
        extra_layouts=list(args.layout),
    )
    # A signal ends the run under way at its next simulation step (in this process; it is
    # dropped) or cancels the unfinished runs at the next poll (0.1 s, on a cluster): the
    # finished runs stay, the summary says incomplete.
    with interrupt.graceful_signals("transport"):
        summary = run_transport(
            args.dataset,
            args.out,
            opts,
            force=args.force,
            workers=args.workers,
            address=args.address,
            progress=not args.no_progress,
        )
    done = summary["this_command"]
    print(
        f"transport: {done['planned']} runs planned, {done['already_done']} already in "
        f"{args.out}, {done['ran']} run now"
    )
    for name, e in summary["entries"].items():
        acc = e["max_ee_accel"]
        print(
            f"{name}: {e['successes']}/{e['layouts_tried']} layouts succeeded"
            + (f", failures {e['failures_by_cause']}" if e["failures_by_cause"] else "")
            + ("" if acc is None else f", largest end-effector acceleration {acc:.2f} m/s^2")
        )
    print(f"wrote {args.out / 'summary.json'} and {args.out / 'dataset'}")
    if interrupt.requested():
        print(
            f"transport: interrupted by {interrupt.reason()}, incomplete "
            f"({args.out / 'summary.json'}); the same command resumes",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 0
