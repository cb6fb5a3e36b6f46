"""Dotted paths into a tree of config dataclasses (``link.channel.delay_s``): listing,
reading, setting with a type check, and checking plain YAML data against the tree.

Generic over the tree (the valve experiment's config and ``drake-teleop sweep``'s grid
keys use it). Every error is a :class:`~drake_teleop.common.errors.ConfigError` of one
line that names the path (and, for an unknown one, the nearest valid paths).
"""

# No `from __future__ import annotations`: the field types are read as real types.
import dataclasses
import difflib
import math
import types
import typing

from drake_teleop.common.errors import ConfigError

__all__ = ["coerce", "get_path", "leaf_paths", "nearest_paths", "set_path", "walk_data"]


def _field_types(cls) -> dict:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def _optional_of(tp):
    """``X`` of ``X | None`` / ``Optional[X]``, else ``None``."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return args[0]
    return None


def leaf_paths(cls, prefix: str = "") -> dict[str, object]:
    """``{path: type}`` of every field of ``cls`` that is not itself a dataclass (nested
    dataclasses are walked; lists and optionals are leaves)."""
    out = {}
    for name, tp in _field_types(cls).items():
        path = f"{prefix}{name}"
        if dataclasses.is_dataclass(tp):
            out.update(leaf_paths(tp, f"{path}."))
        else:
            out[path] = tp
    return out


def nearest_paths(path: str, known, n: int = 3) -> list[str]:
    """The ``n`` known paths closest to ``path`` (by spelling, then by its last name)."""
    known = list(known)
    close = difflib.get_close_matches(path, known, n=n, cutoff=0.5)
    last = path.rsplit(".", 1)[-1]
    by_name = [k for k in known if k.rsplit(".", 1)[-1] == last]
    near = list(dict.fromkeys(by_name + close))[:n]
    return near or difflib.get_close_matches(path, known, n=n, cutoff=0.0)


def get_path(obj, path: str):
    """The value at ``path`` in the dataclass ``obj``."""
    for name in path.split("."):
        obj = getattr(obj, name)
    return obj


def _type_name(tp) -> str:
    inner = _optional_of(tp)
    if inner is not None:
        return f"{_type_name(inner)} or null"
    if typing.get_origin(tp) is list:
        return f"a list ({_type_name(typing.get_args(tp)[0])} each)"
    if dataclasses.is_dataclass(tp):
        return f"a mapping ({tp.__name__})"
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


def coerce(tp, value, where: str):
    """``value`` (plain data, as YAML gives it) as a value of type ``tp``: an integer where
    a number goes becomes a float, a mapping where a dataclass goes becomes one (its other
    fields at their defaults).

    Raises:
        ConfigError: ``"<where>: must be <type>, got <value>"`` (one line).
    """
    inner = _optional_of(tp)
    if inner is not None:
        return None if value is None else coerce(inner, value, where)
    bad = ConfigError(f"{where}: must be {_type_name(tp)}, got {value!r}")
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    if typing.get_origin(tp) is list:
        if not isinstance(value, list):
            raise bad
        (item,) = typing.get_args(tp)
        return [coerce(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
    if dataclasses.is_dataclass(tp):
        if dataclasses.is_dataclass(value) and isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise bad
        walk_data(tp, value, f"{where}.")
        types_ = _field_types(tp)
        return tp(**{k: coerce(types_[k], v, f"{where}.{k}") for k, v in value.items()})
    raise bad


def walk_data(cls, data, prefix: str = "") -> None:
    """Check plain data (a YAML mapping) against the dataclass ``cls``: every key is a
    field, every value has the field's type, every number is finite.

    Raises:
        ConfigError: one line naming the first bad path (an unknown key with the nearest
            valid paths).
    """
    where = prefix.rstrip(".") or "the config"
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: must be a mapping of {cls.__name__}'s fields, got {data!r}")
    types_ = _field_types(cls)
    for key, value in data.items():
        path = f"{prefix}{key}"
        if key not in types_:
            known = [f"{prefix}{k}" for k in types_]
            raise ConfigError(
                f"{path}: unknown field; nearest: {', '.join(nearest_paths(path, known))}"
            )
        tp = types_[key]
        if dataclasses.is_dataclass(tp):
            walk_data(tp, value, f"{path}.")
            continue
        v = coerce(tp, value, path)
        _check_finite(v, path)


def _check_finite(value, path: str) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{path}: must be a finite number, got {value!r}")
    if isinstance(value, list):
        for i, v in enumerate(value):
            _check_finite(v, f"{path}[{i}]")


def set_path(obj, path: str, value) -> None:
    """Set the field at ``path`` of the dataclass ``obj`` (in place) to ``value``, checked
    and converted by :func:`coerce` against the field's type.

    Raises:
        ConfigError: an unknown path (naming the nearest) or a value of the wrong type.
    """
    names = path.split(".")
    target = obj
    for i, name in enumerate(names):
        types_ = _field_types(type(target))
        if name not in types_:
            known = leaf_paths(type(obj))
            raise ConfigError(
                f"{path}: not a config path; nearest: {', '.join(nearest_paths(path, known))}"
            )
        if i == len(names) - 1:
            if dataclasses.is_dataclass(types_[name]):
                raise ConfigError(f"{path}: is a section; name one of its fields")
            setattr(target, name, coerce(types_[name], value, path))
        else:
            target = getattr(target, name)
            if not dataclasses.is_dataclass(target):
                raise ConfigError(f"{path}: {'.'.join(names[: i + 1])} has no fields")
