"""Loading YAML inputs with one-line errors that name the file, the line and the field.

Every YAML file the package reads (scenes, robots, bilateral and valve experiment
configs, sweep specs, the YAML a manifest records) goes through :func:`check_yaml` first:
a syntax error (a tab used for indentation, an unclosed bracket...) is one line with the
line and column, and a key given twice in one mapping is refused with both lines (plain
YAML loaders keep the last one silently). :func:`load_typed` (a file) and
:func:`load_typed_text` (text) then hand the text to ``pydrake.common.yaml.yaml_load_typed``
(which rejects unknown keys and wrong types) and add what it lets through: a NaN or an
infinity in any float field (YAML's ``.nan`` / ``.inf``), found by :func:`find_non_finite`
wherever it sits. :func:`load_yaml_data` gives the plain data, for inputs checked by hand.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import yaml

from drake_teleop.common.errors import ConfigError

__all__ = [
    "check_yaml",
    "find_non_finite",
    "load_typed",
    "load_typed_text",
    "load_yaml_data",
    "one_line",
    "read_yaml_text",
]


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


_MERGE_TAG = "tag:yaml.org,2002:merge"


def _syntax_message(e: yaml.YAMLError, text: str) -> str:
    """``line L, column C: <problem>`` of a YAML error, in one line."""
    if isinstance(e, yaml.reader.ReaderError):  # a character YAML does not allow
        line = text.count("\n", 0, e.position) + 1
        code = e.character if isinstance(e.character, int) else ord(e.character)
        return f"line {line}: character U+{code:04X} is not allowed in YAML"
    mark = getattr(e, "problem_mark", None)
    problem = getattr(e, "problem", None) or one_line(e)
    if "'\\t'" in problem:  # the scanner's words for a tab where a token should start
        problem = "a tab character where YAML needs spaces (YAML indents with spaces only)"
    context, context_mark = getattr(e, "context", None), getattr(e, "context_mark", None)
    if context and context_mark is not None:
        problem += f" ({context} at line {context_mark.line + 1})"
    return f"line {mark.line + 1}, column {mark.column + 1}: {problem}" if mark else problem


def _duplicate_key(root) -> str | None:
    """``key 'path' appears twice ... (lines A and B)`` for the first key given twice in
    one mapping of the composed document ``root``, or ``None``."""
    todo = [(root, "")]
    seen = set()  # an anchored node reached again through an alias is walked once
    while todo:  # a loop, not recursion: nesting depth is the file's to choose
        node, path = todo.pop()
        if node is None or id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            first_line = {}
            for key, value in node.value:
                name = path
                if isinstance(key, yaml.ScalarNode) and key.tag != _MERGE_TAG:
                    name = f"{path}.{key.value}" if path else key.value
                    line = key.start_mark.line + 1
                    if (key.tag, key.value) in first_line:
                        return (
                            f"key {name!r} appears twice in one mapping (lines "
                            f"{first_line[key.tag, key.value]} and {line}); YAML would keep "
                            "only the last: remove one"
                        )
                    first_line[key.tag, key.value] = line
                todo.append((value, name))
        elif isinstance(node, yaml.SequenceNode):
            todo.extend((v, f"{path}[{i}]") for i, v in enumerate(node.value))
    return None


def check_yaml(text: str, where: str, *, what: str | None = None, error=ConfigError):
    """Refuse YAML that does not parse, or that gives a key twice in one mapping.

    Args:
        text: the YAML.
        where: what it came from (a file name), first in the messages.
        what: what it should be ("bilateral config"): the message then reads
            ``<where> is not a valid <what>: ...``; ``None``: ``<where> is not valid YAML``.
        error: the exception type to raise (a subclass of ``InputError``).

    Returns:
        The composed document (``yaml.Node``), or ``None`` for an empty one.

    Raises:
        ``error``: one line naming ``where`` and the line (and for a duplicate key, the
            key's path and both lines).
    """
    head = f"{where} is not a valid {what}" if what else f"{where} is not valid YAML"
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as e:
        raise error(f"{head}: {_syntax_message(e, text)}") from None
    except RecursionError:
        raise error(f"{head}: nested too deeply") from None
    dup = _duplicate_key(root)
    if dup:
        raise error(f"{where}: {dup}")
    return root


def read_yaml_text(path, *, what: str, error=ConfigError) -> str:
    """The text of the YAML file ``path``, checked by :func:`check_yaml`.

    Raises:
        ``error``: no such file, unreadable, not UTF-8, or refused by :func:`check_yaml`.
    """
    path = Path(path)
    if not path.is_file():
        raise error(f"no {what} file at {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise error(
            f"{path} is not a valid {what}: not UTF-8 text ({e.reason} at byte {e.start})"
        ) from None
    except OSError as e:
        raise error(f"cannot read {what} file {path}: {e.strerror}") from None
    check_yaml(text, str(path), what=what, error=error)
    return text


def load_yaml_data(text: str, where: str, *, what: str | None = None, error=ConfigError):
    """The plain data (dicts, lists, scalars) of YAML ``text`` checked by :func:`check_yaml`;
    ``None`` for an empty document."""
    check_yaml(text, where, what=what, error=error)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:  # composing passed; a constructor can still refuse a value
        head = f"{where} is not a valid {what}" if what else f"{where} is not valid YAML"
        raise error(f"{head}: {_syntax_message(e, text)}") from None


def load_typed_text(schema, text: str, where: str, *, what: str, error=ConfigError):
    """:func:`load_typed` of YAML ``text`` that came from ``where`` (a file, a manifest's
    field)."""
    from pydrake.common.yaml import yaml_load_typed

    root = check_yaml(text, where, what=what, error=error)
    if root is None:
        raise error(f"{where} is not a valid {what}: it is empty (no YAML mapping)")
    try:
        obj = yaml_load_typed(schema=schema, data=text)
    except Exception as e:  # Drake raises RuntimeError (schema) or yaml errors (syntax).
        raise error(f"{where} is not a valid {what}: {one_line(e)}") from None
    bad = find_non_finite(obj)
    if bad:
        raise error(f"{where}: field {bad} is not a finite number (NaN or inf)")
    return obj


def load_typed(schema, path, *, what: str, error=ConfigError):
    """Load ``path`` as a ``schema`` dataclass and reject non-finite numbers.

    Args:
        schema: the dataclass type.
        path: the YAML file.
        what: what the file should be, for the messages ("bilateral config").
        error: the exception type to raise (a subclass of ``InputError``).

    Raises:
        ``error``: no such file, not YAML (the line), a key given twice (both lines), an
            unknown key, a wrong type, or a NaN/inf field; the message is one line and
            names the file (and the field where known).
    """
    path = Path(path)
    text = read_yaml_text(path, what=what, error=error)
    return load_typed_text(schema, text, str(path), what=what, error=error)
