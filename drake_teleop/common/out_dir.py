"""Where a command writes: the one check of every output folder (``--out``, ``--dir``...).

:func:`check_out_dir` decides, before any work and without leaving anything behind,
whether a folder can be written to or made: an existing file, a dangling symbolic link,
a path under a file, or a place the file system refuses (``/proc``, a read-only mount, a
folder without write permission) is one line naming the option and the reason.
:func:`make_out_dir` checks and creates it. What a command then does with an existing
folder (refuse a non-empty one, resume a sweep) is the command's to decide.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from drake_teleop.common.errors import InputError

__all__ = ["check_out_dir", "make_out_dir"]


def _can_create_in(folder: Path) -> str | None:
    """Why nothing can be created in the existing ``folder``, or ``None``.

    Tried for real (a hidden empty folder made and removed at once): permissions, a
    read-only mount and pseudo file systems all answer the same way, and root's
    ``os.access`` says yes to everything.
    """
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".drake_teleop-probe-", dir=folder))
    except OSError as e:
        return e.strerror or str(e)
    return None


def check_out_dir(out, *, option: str = "--out", error=InputError) -> Path:
    """``out`` as a ``Path``, if it is a folder that can be written to or made.

    Creates nothing (the probe of :func:`_can_create_in` is removed at once).

    Args:
        out: the folder.
        option: the option that named it, first in the messages.
        error: the exception type to raise (a subclass of ``InputError``).

    Raises:
        ``error``: one line: ``out`` is a file, a dangling symbolic link, under a file or
            a dangling link, or in a place where nothing can be created (with the system's
            reason).
    """
    path = Path(out)
    try:
        return _check(path, option)
    except _Refused as e:
        raise error(str(e)) from None
    except (OSError, ValueError) as e:  # a name too long, a NUL byte...
        raise error(f"{option} {path}: not a usable path ({e})") from None


class _Refused(Exception):
    pass


def _check(path: Path, option: str) -> Path:
    if path.is_symlink() and not path.exists():
        raise _Refused(
            f"{option} {path} is a symbolic link to {os.readlink(path)}, which does not exist"
        )
    if path.exists():
        if not path.is_dir():
            raise _Refused(f"{option} {path} exists and is not a folder")
        why = _can_create_in(path)
        if why:
            raise _Refused(f"{option} {path}: cannot write into this folder ({why})")
        return path
    # The nearest part of the path that exists decides whether the rest can be made.
    above = path.absolute().parent
    while not os.path.lexists(above) and above != above.parent:
        above = above.parent
    if above.is_symlink() and not above.exists():
        raise _Refused(
            f"{option} {path} is under {above}, a symbolic link to {os.readlink(above)}, "
            "which does not exist"
        )
    if not above.is_dir():
        raise _Refused(f"{option} {path} is under {above}, which is a file, not a folder")
    why = _can_create_in(above)
    if why:
        raise _Refused(f"{option} {path}: cannot create a folder in {above} ({why})")
    return path


def make_out_dir(out, *, option: str = "--out", error=InputError) -> Path:
    """:func:`check_out_dir`, then the folder (and its parents) created."""
    path = check_out_dir(out, option=option, error=error)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # checked above; the file system can still change in between
        raise error(f"{option} {path}: cannot create the folder ({e.strerror or e})") from None
    return path
