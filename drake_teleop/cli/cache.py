"""``drake-teleop cache``: list or clear the NN mapping cache."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from drake_teleop.common.errors import (
    EXIT_OK,
    InputError,
)
from drake_teleop.tasks.valve.fits import CACHE_GLOB, cache_entries, default_cache_dir

EPILOG = (
    "The cache folder is $DRAKE_TELEOP_CACHE or ~/.cache/drake_teleop/mappings. "
    "'clear' deletes only cache entries (flow_*.npz and unfinished .flow_*.tmp files), "
    "after asking (or with --yes). exit status: 0 done; 2 bad input or clearing refused."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=["list", "clear"], help="what to do")
    parser.add_argument(
        "--dir", type=Path, default=None, help="the cache folder (default: as below)"
    )
    parser.add_argument("--yes", action="store_true", help="clear without asking")


def _entries_to_clear(cache_dir: Path) -> list[Path]:
    """The files ``clear`` deletes; refuses, before anything is deleted, when something
    named like an entry is not a file (a folder there is not ours to remove)."""
    found = sorted(cache_dir.glob(CACHE_GLOB)) + sorted(cache_dir.glob(".flow_*.tmp"))
    # A symbolic link is an entry too: unlinking removes the link, never its target.
    odd = [p for p in found if not (p.is_symlink() or p.is_file())]
    if odd:
        more = f" (and {len(odd) - 1} more)" if len(odd) > 1 else ""
        raise InputError(
            f"{odd[0]}{more} is named like a cache entry but is not a file; move it out of "
            f"{cache_dir} and clear again (nothing was deleted)"
        )
    return found


def run(args: argparse.Namespace) -> int:
    cache_dir = args.dir if args.dir is not None else default_cache_dir()
    if cache_dir.exists() and not cache_dir.is_dir():
        raise InputError(f"--dir {cache_dir} is not a folder")
    if not cache_dir.is_dir():
        print(f"{cache_dir}: no cache (the folder does not exist)")
        return EXIT_OK
    if args.action == "list":
        entries = cache_entries(cache_dir)
        print(f"{cache_dir}: {len(entries)} entr{'y' if len(entries) == 1 else 'ies'}")
        for e in entries:
            when = time.strftime("%Y-%m-%d %H:%M", time.localtime(e["mtime"]))
            print(f"  {e['path'].name}  {e['bytes'] / 1024:7.1f} KiB  {when}  {e['status']}")
        return EXIT_OK
    files = _entries_to_clear(cache_dir)
    if not files:
        print(f"{cache_dir}: nothing to clear")
        return EXIT_OK
    size = sum(p.lstat().st_size for p in files) / 1024
    question = f"delete {len(files)} cache file(s) ({size:.1f} KiB) in {cache_dir}?"
    if not args.yes:
        if not sys.stdin.isatty():
            raise InputError(f"{question} Not asked (stdin is not a terminal): pass --yes")
        answer = input(f"{question} [y/N] ").strip().lower()
        if answer not in ("y", "yes"):
            print("nothing deleted")
            return EXIT_OK
    for k, p in enumerate(files):
        try:
            p.unlink(missing_ok=True)
        except OSError as e:  # checked above; permissions can still refuse
            raise InputError(
                f"cannot delete {p} ({e.strerror}): {k} of {len(files)} cache file(s) deleted, "
                "the others kept"
            ) from None
    others = [p for p in cache_dir.iterdir() if p not in files]
    kept = f"; {len(others)} other file(s) kept" if others else ""
    print(f"deleted {len(files)} cache file(s) from {cache_dir}{kept}")
    return EXIT_OK
