"""``manifest.json``: what a run folder was made by, enough to make it again.

A manifest holds the full command line, the command's options (the parsed namespace,
read generically, so new options are recorded without edits here; a command whose
options default to "not given", as ``valve``'s do, records the ones given), the resolved
configuration the command passes in (``valve``: its experiment config as YAML and as a
mapping, the scene as loaded, each trial's parameters), the seeds, the versions of Python
and the libraries, the git commit when the package runs from a checkout, the machine, and
the start and end times.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import os
import platform
import subprocess
import sys
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path

from drake_teleop.common.errors import InputError
from drake_teleop.common.io import write_json_atomic
from drake_teleop.common.machine import cpu_model

__all__ = ["MANIFEST_FORMAT", "Manifest", "git_commit", "load_manifest", "versions"]

#: The ``format`` field of every manifest; :func:`load_manifest` checks it.
MANIFEST_FORMAT = "drake_teleop.common.manifest/1"

_PACKAGES = ("drake", "torch", "numpy", "numba", "drake_teleop")


class ManifestError(InputError):
    """A file is not a manifest this version can rerun."""


def versions() -> dict:
    """Versions of Python and of the packages a run depends on (``None``: not installed)."""
    out = {"python": sys.version.split()[0]}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit() -> dict | None:
    """``{"commit", "dirty"}`` of the checkout the package is imported from, or ``None``
    (an installed wheel, or no git)."""
    here = Path(__file__).resolve().parent
    try:
        top = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--show-toplevel"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        if top.returncode != 0 or not (Path(top.stdout.strip()) / "drake_teleop").is_dir():
            return None
        root = top.stdout.strip()
        rev = subprocess.run(
            ["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
        )
        status = subprocess.run(
            ["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if rev.returncode != 0:
        return None
    return {"commit": rev.stdout.strip(), "dirty": bool(status.stdout.strip())}


def _machine() -> dict:
    return {
        "hostname": platform.node(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": cpu_model(),
        "cpus": os.cpu_count(),
        "load_avg_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _options(args: argparse.Namespace) -> dict:
    # Every option the parser produced; paths as strings, so the JSON round-trips.
    return {
        k: (os.fspath(v) if isinstance(v, os.PathLike) else v)
        for k, v in vars(args).items()
        if not callable(v)
    }


class Manifest:
    """A run folder's ``manifest.json``, written when the run starts and again at its end.

    Args:
        out: the run folder.
        command: the subcommand (``"valve"``...).
        args: the parsed options (all of ``vars(args)`` is recorded).
        argv: the command line (default ``sys.argv``).
    """

    def __init__(self, out, command: str, args: argparse.Namespace, argv=None):
        self.path = Path(out) / "manifest.json"
        self.data = {
            "format": MANIFEST_FORMAT,
            "command": command,
            "argv": list(sys.argv if argv is None else argv),
            "cwd": os.getcwd(),
            "options": _options(args),
            "config": {},
            "seeds": {},
            "versions": versions(),
            "git": git_commit(),
            "machine": _machine(),
            "start_time": _now(),
            "end_time": None,
            "status": "running",
        }

    def record(self, *, config: dict | None = None, seeds: dict | None = None) -> None:
        """Add resolved configuration and seeds, and write the manifest."""
        self.data["config"].update(config or {})
        self.data["seeds"].update(seeds or {})
        self.write()

    def finish(self, status: str, error: str | None = None) -> None:
        """Record the end time and how the run ended (``complete``, ``interrupted``,
        ``crashed``...), and the error that ended it, if any."""
        self.data["end_time"] = _now()
        self.data["status"] = status
        if error is not None:
            self.data["error"] = error
        self.write()

    @contextlib.contextmanager
    def on_error(self) -> Iterator[Manifest]:
        """A block after which the manifest never still says ``running``: an exception
        escaping it marks the run ``crashed`` (the error in ``error``), a
        ``KeyboardInterrupt`` ``interrupted``; the exception goes on."""
        try:
            yield self
        except BaseException as e:
            if self.data["status"] == "running":
                if isinstance(e, KeyboardInterrupt):
                    self.finish("interrupted")
                else:
                    self.finish("crashed", error=f"{type(e).__name__}: {' '.join(str(e).split())}")
            raise

    def write(self) -> Path:
        return write_json_atomic(self.path, self.data)


def load_manifest(path, command: str) -> dict:
    """A manifest written by ``drake-teleop <command>``.

    Raises:
        ManifestError: no such file, not JSON, not a manifest, or another command's.
    """
    path = Path(path)
    if not path.is_file():
        raise ManifestError(f"no manifest file at {path}")

    def no_duplicates(pairs):  # json keeps the last of a key given twice, silently
        data = dict(pairs)
        if len(data) < len(pairs):
            seen = set()
            twice = next(k for k, _ in pairs if k in seen or seen.add(k))
            raise ManifestError(f"{path}: key {twice!r} appears twice in one JSON object")
        return data

    try:
        data = json.loads(path.read_text(), object_pairs_hook=no_duplicates)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ManifestError(f"{path} is not a readable manifest: {e}") from None
    except RecursionError:
        raise ManifestError(f"{path} is not a readable manifest: nested too deeply") from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise ManifestError(f"{path} is not a drake_teleop manifest (format {MANIFEST_FORMAT})")
    if data.get("command") != command:
        raise ManifestError(
            f"{path} is a manifest of 'drake-teleop {data.get('command')}', not of {command}"
        )
    for key in ("options", "config"):
        if not isinstance(data.get(key), dict):
            raise ManifestError(f"{path}: field {key!r} must be a mapping")
    return data
