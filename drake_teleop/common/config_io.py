"""Loading typed YAML configs with one-line errors that name the file and the field.

:func:`load_typed` wraps ``pydrake.common.yaml.yaml_load_typed`` (which rejects unknown
keys and wrong types) and adds what it lets through: a NaN or an infinity in any float
field (YAML's ``.nan`` / ``.inf``), found by :func:`find_non_finite` wherever it sits.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from drake_teleop.common.errors import ConfigError

__all__ = ["find_non_finite", "load_typed", "one_line"]


def one_line(text) -> str:
    """``text`` with its whitespace (newlines included) collapsed to single spaces."""
    return " ".join(str(text).split())


def find_non_finite(obj, prefix: str = "") -> str | None:
    """The dotted path of the first NaN or infinite number in a config, or ``None``.

    Walks dataclasses, lists, tuples and dicts (``local.valves[1].params.friction_torque``).
    """
    if isinstance(obj, bool):
        return None
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (prefix or "<value>")
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            bad = find_non_finite(getattr(obj, f.name), f"{prefix}.{f.name}" if prefix else f.name)
            if bad:
                return bad
        return None
    if isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            bad = find_non_finite(v, f"{prefix}[{i}]")
            if bad:
                return bad
        return None
    if isinstance(obj, dict):
        for k, v in obj.items():
            bad = find_non_finite(v, f"{prefix}.{k}" if prefix else str(k))
            if bad:
                return bad
    return None


def load_typed(schema, path, *, what: str, error=ConfigError):
    """Load ``path`` as a ``schema`` dataclass and reject non-finite numbers.

    Args:
        schema: the dataclass type.
        path: the YAML file.
        what: what the file should be, for the messages ("bilateral config").
        error: the exception type to raise (a subclass of ``InputError``).

    Raises:
        ``error``: no such file, not YAML, an unknown key, a wrong type, or a NaN/inf field;
            the message is one line and names the file (and the field where known).
    """
    from pydrake.common.yaml import yaml_load_typed

    path = Path(path)
    if not path.is_file():
        raise error(f"no {what} file at {path}")
    try:
        obj = yaml_load_typed(schema=schema, filename=str(path))
    except Exception as e:  # Drake raises RuntimeError (schema) or yaml errors (syntax).
        raise error(f"{path} is not a valid {what}: {one_line(e)}") from None
    bad = find_non_finite(obj)
    if bad:
        raise error(f"{path}: field {bad} is not a finite number (NaN or inf)")
    return obj
