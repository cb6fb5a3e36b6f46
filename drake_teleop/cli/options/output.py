"""Output folders of the commands: fresh by default, never written over unasked; whether a
path can be a folder at all is :mod:`drake_teleop.common.out_dir`'s to decide."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from drake_teleop.common.errors import EXIT_FAILED_TRIALS, EXIT_INTERRUPTED, EXIT_OK, InputError
from drake_teleop.common.out_dir import check_out_dir, make_out_dir


def fresh_run_dir(prefix: str, root: Path = Path("runs")) -> Path:
    """A folder name under ``root`` that does not exist yet: ``<prefix>-<timestamp>[-k]``."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = root / f"{prefix}-{stamp}"
    k = 1
    while out.exists():
        out = root / f"{prefix}-{stamp}-{k}"
        k += 1
    return out


def prepare_out_dir(out: Path | None, force: bool, *, command: str) -> Path:
    """The folder a command writes into, created.

    Args:
        out: the user's ``--out``, or ``None`` for a fresh folder under ``runs/``.
        force: allow writing into an existing non-empty folder.
        command: the subcommand's name, for the folder prefix and the messages.

    Raises:
        InputError: ``out`` cannot be a folder (a file, a dangling link, under a file, a
            place nothing can be created: :func:`~drake_teleop.common.out_dir.check_out_dir`),
            or is a non-empty folder and ``force`` is False.
    """
    out = check_out_dir(fresh_run_dir(command) if out is None else Path(out))
    if out.is_dir() and any(out.iterdir()) and not force:
        raise InputError(
            f"--out {out} exists and is not empty; choose another "
            "--out or pass --force to write into it (files of the same names are replaced)"
        )
    return make_out_dir(out)


def report_trials(summary: dict, out: Path) -> None:
    """Prints what a set of trials left in its ``summary.json``: each failed trial's error
    (stderr) and the counts by status."""
    for r in summary["trials"]:
        if r["status"] == "failed":
            print(f"{r['method']} trial {r['trial_index']} failed: {r['error']}", file=sys.stderr)
    c = summary["trial_counts"]
    print(
        f"\nwrote {out / 'summary.json'}: {c['ok']} trial(s) ok, {c['failed']} failed, "
        f"{c['interrupted']} interrupted, {c['not_run']} not run"
    )


def trials_exit_status(summary: dict, stopped: bool) -> int:
    """A trial command's exit status: stopped by a signal, some trial failed, or all ok."""
    if stopped:
        return EXIT_INTERRUPTED
    return EXIT_FAILED_TRIALS if summary["trial_counts"]["failed"] else EXIT_OK
