"""``drake-teleop reliability``: the valve task under delay, loss and an outage."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from drake_teleop.cli.options.output import prepare_out_dir
from drake_teleop.common import interrupt
from drake_teleop.common.errors import EXIT_INTERRUPTED, EXIT_OK
from drake_teleop.studies.reliability import run_study


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="the folder that gets RELIABILITY.md, results.json and reliability_force.png "
        "(default: a fresh one under runs/)",
    )
    parser.add_argument(
        "--force", action="store_true", help="allow writing into an existing non-empty --out"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="0 and 100 ms delays, 30 %% loss and the outage only (a few minutes)",
    )


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    out = prepare_out_dir(args.out, args.force, command="reliability")
    print(f"reliability study{' (quick)' if args.quick else ''} -> {out}")
    # The handlers stay while the outputs are written: a second Ctrl-C exits at once.
    with interrupt.graceful_signals("reliability"):
        results = run_study(out, quick=args.quick)
        print((out / "RELIABILITY.md").read_text())
        print(f"wrote {out / 'RELIABILITY.md'} in {results['total_wall_s'] / 60:.1f} min")
        return EXIT_OK if results["complete"] else EXIT_INTERRUPTED
