"""Atomic file writes: every file a command writes appears whole or not at all.

Each writer puts its bytes into a temporary file in the destination's folder (same file
system, so the final ``os.replace`` is an atomic rename) and renames it over the
destination only once the bytes are flushed. A crash, a Ctrl-C or a full disk mid-write
leaves the old file (or none) and at worst a hidden ``.<name>.*.tmp`` that the next
successful write of that name does not care about.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import numpy as np

__all__ = [
    "atomic_path",
    "jsonable",
    "save_figure_atomic",
    "savez_atomic",
    "write_bytes_atomic",
    "write_json_atomic",
    "write_text_atomic",
]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _make_temp(path: Path, suffix: str = "") -> tuple[int, str]:
    # mkstemp makes the file 0600; the result should have the permissions a plain open()
    # would give it (0666 less the umask), as every other file the user writes.
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix + ".tmp")
    os.chmod(tmp, 0o666 & ~_umask())
    return fd, tmp


@contextlib.contextmanager
def _atomic_file(path: Path, mode: str) -> Iterator[IO]:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _make_temp(path)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_path(path, *, suffix: str = "") -> Iterator[Path]:
    """A temporary path next to ``path`` for a writer that wants a file name; renamed to
    ``path`` when the block ends without an exception, removed otherwise.

    Args:
        path: the destination.
        suffix: the temporary name's ending (some writers pick the format from it).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _make_temp(path, suffix)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with _atomic_file(Path(path), "wb") as f:
        f.write(data)
    return Path(path)


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def jsonable(x):
    """``x`` with numpy values as Python ones and non-finite floats as ``None`` (strict JSON)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return jsonable(x.item())
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_json_atomic(path, obj, *, indent: int = 2) -> Path:
    """Write ``obj`` as strict JSON (NaN/inf as ``null``, see :func:`jsonable`) atomically."""
    text = json.dumps(jsonable(obj), indent=indent, allow_nan=False)
    return write_text_atomic(path, text + "\n")


def savez_atomic(path, *, compressed: bool = True, **arrays) -> Path:
    """``np.savez[_compressed](path, **arrays)`` atomically (``path`` is used as given: no
    ``.npz`` is appended)."""
    save = np.savez_compressed if compressed else np.savez
    with _atomic_file(Path(path), "wb") as f:
        save(f, **arrays)
    return Path(path)


def save_figure_atomic(fig, path, **savefig_kwargs) -> Path:
    """``fig.savefig(path, ...)`` atomically; the format follows ``path``'s suffix."""
    path = Path(path)
    fmt = savefig_kwargs.pop("format", path.suffix.lstrip(".") or "png")
    with _atomic_file(path, "wb") as f:
        fig.savefig(f, format=fmt, **savefig_kwargs)
    return path
