"""``drake-teleop sweep``: a study of many valve or pick-and-place trials on a Dask cluster."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from drake_teleop.cli.options.record import add_record_arguments, record_config_from_args
from drake_teleop.cli.options.values import add_no_limits_argument, positive_int
from drake_teleop.common import interrupt
from drake_teleop.common.errors import EXIT_INTERRUPTED, InputError
from drake_teleop.common.out_dir import check_out_dir
from drake_teleop.common.plan import announce
from drake_teleop.recording.dataset import check_lerobot
from drake_teleop.sweep.sweep import run_sweep
from drake_teleop.sweep.sweep_config import load_sweep_spec, sweep_plan

HELP = "run a study (tasks x methods x grid x trials) of valve or pick-and-place trials on Dask"

EPILOG = (
    "Rerunning with the same --out resumes: finished trials are not run again. "
    "exit status: 0 every trial ran; 2 bad input (one line names the spec key or option; no "
    "trial ran); 3 the results hold failed trials (each recorded with its error; "
    "--retry-failed reruns them); 130 stopped by Ctrl-C or SIGTERM (the rows so far are kept, "
    'the aggregate covers them, status.json says "complete": false; the same command '
    "resumes)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", type=Path, help="the sweep spec (YAML; see studies/*.yaml)")
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=2,
        help="worker processes of the local Dask cluster (default: 2; ignored with --address)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a local cluster)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="results folder (default: runs/sweep-<name>); an existing one of the same spec "
        "resumes",
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        default=None,
        help="NN mapping cache shared by the workers (default: $DRAKE_TELEOP_CACHE or "
        "~/.cache/drake_teleop/mappings; on a cluster, a path every worker sees)",
    )
    parser.add_argument(
        "--retry-failed",
        action="store_true",
        help="when resuming, run the trials that failed again (their rows are replaced)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_record_arguments(
        parser,
        what="each trial run, into its own folder (trials/<trial>/dataset),",
        record_to="several workers write a sweep's trials at once, so each trial records "
        "into its own folder (trials/<trial>/dataset)",
    )
    add_no_limits_argument(parser)


def run(args: argparse.Namespace) -> int:

    # Bad input raises InputError (SweepSpecError, SweepFolderError, RecordOptionError,
    # DatasetError): one line, exit 2.
    record = record_config_from_args(args)
    spec = load_sweep_spec(args.spec, limits=not args.no_limits)
    if record.active and spec.runner == "pick":
        raise InputError(
            f"--record: {args.spec} sweeps a pick-and-place task; a sweep records valve trials only"
        )
    if record.active:
        check_lerobot()  # here: on the workers every trial would fail for it
    announce(sweep_plan(spec, workers=1 if args.address else args.workers))
    out = args.out if args.out is not None else Path("runs") / f"sweep-{spec.name}"
    if args.cache_dir is not None:  # made by the workers: a bad one would fail every trial
        check_out_dir(args.cache_dir, option="--cache-dir")
    try:
        # A signal stops the sweep at its next poll (0.1 s): the rows so far stay, the
        # aggregate is written from them and marked incomplete.
        with interrupt.graceful_signals("sweep"):
            stats = run_sweep(
                spec,
                out,
                workers=args.workers,
                address=args.address,
                cache_dir=args.cache_dir,
                retry_failed=args.retry_failed,
                progress=not args.no_progress,
                record=record if record.active else None,
            )
    except OSError as e:
        if args.address:
            raise InputError(f"cannot reach the Dask scheduler at {args.address}: {e}") from None
        raise
    print(
        f"sweep {spec.name}: {stats['trials']} trials, {stats['ran']} run, "
        f"{stats['skipped']} already done, {stats['failed']} failed now, "
        f"{stats['failed_total']} failed in the results; {stats['wall_s']:.1f} s "
        f"on {stats['workers']} worker(s) ({stats['startup_s']:.1f} s start-up), engine "
        f"overhead {stats['overhead_per_trial_s']:.3f} s per trial"
    )
    print(f"wrote {out / 'results.parquet'}, {out / 'results.csv'}, {out / 'aggregate.md'}")
    if stats["stopped"]:
        print(
            f"sweep {spec.name}: interrupted by {stats['stopped']}, incomplete "
            f"({out / 'status.json'}); the same command resumes",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 3 if stats["failed_total"] else 0
