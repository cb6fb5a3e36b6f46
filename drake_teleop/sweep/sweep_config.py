"""The spec of a study: ``drake-teleop sweep SPEC.yaml`` (see :mod:`.sweep`).

A spec names the scene(s), the methods, the trials per method and grid point, the seed
the trials derive from, how many valves to turn, and a grid: a Cartesian product of
mapping fit parameters (by name) and ``drake-teleop valve`` options (by long name,
dashes as underscores). :func:`load_sweep_spec` checks all of it and raises
:class:`SweepSpecError` with one line naming the key, before any trial runs.

The spec is read as plain YAML and checked here rather than with ``yaml_load_typed``: its
grid holds values of mixed types keyed by names that are only known from the fit
functions' signatures and the valve command's options.
"""

from __future__ import annotations

import argparse
import inspect
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

from drake_teleop.common.errors import InputError
from drake_teleop.tasks.valve.fits import METHODS

#: Top-level keys of a spec and what they hold.
SPEC_KEYS = ("name", "scene", "methods", "trials", "seed", "valves", "grid")

#: ``valve`` options a grid cannot vary: the spec's top level sets them, or they concern
#: one interactive run rather than a trial.
_NOT_SWEEPABLE = {
    "method": "use the top-level 'methods'",
    "trials": "use the top-level 'trials'",
    "seed": "use the top-level 'seed'",
    "scene": "use the top-level 'scene' (a list sweeps scenes)",
    "valves": "use the top-level 'valves'",
    "out": "the sweep writes each trial's folder itself",
    "force": "the sweep writes each trial's folder itself",
    "meshcat": "a sweep runs without a viewer",
    "parallel_sides": "a sweep already keeps every core busy with its workers' trials",
    "no_plots": "a sweep's trials write no plots",
    "from_manifest": "a sweep reruns through its own results",
    "local": "robots over LCM are one run's hardware, not a study axis",
    "remote": "robots over LCM are one run's hardware, not a study axis",
    "lcm_url": "robots over LCM are one run's hardware, not a study axis",
    "fake_driver": "robots over LCM are one run's hardware, not a study axis",
    "help": "not an option",
}

#: Ranges of the fit parameters (lower, upper, lower open?, upper open?); ``None`` is
#: unbounded. Names absent here take any value of the default's type.
_FIT_RANGES = {
    "mu": (0.0, 1.0, True, True),
    "beta_position": (0.0, 1.0, True, False),
    "beta_orientation": (0.0, 1.0, True, False),
    "position_tolerance": (0.0, None, True, True),
    "orientation_tolerance": (0.0, None, True, True),
    "max_kernels": (1, None, False, True),
    "patience": (1, None, False, True),
    "coupling_layers": (1, None, False, True),
    "hidden_units": (1, None, False, True),
    "jacobian_samples": (1, None, False, True),
    "max_seconds": (0.0, None, True, True),
    "max_steps": (1, None, False, True),
    "coupling_hidden_layers": (1, None, False, True),
    "orientation_hidden_layers": (1, None, False, True),
    "orientation_units": (1, None, False, True),
    "scale_bound": (0.0, None, True, True),
    "learning_rate": (0.0, None, True, True),
}

#: Fit-function arguments that are not parameters of the fit.
_NOT_FIT_PARAMS = {"cls", "self", "local", "remote", "progress", "callback", "seed"}


class SweepSpecError(InputError):
    """A sweep spec (or a command-line value for it) is malformed: one line, naming it."""


def fit_parameters() -> dict[str, dict[str, object]]:
    """``{method: {parameter: default}}`` of the fit functions a grid can vary.

    Read from the signatures of ``IterativeMapping.fit`` and ``FlowMapping.fit`` (the NN
    method), so a new fit option is sweepable without an edit here. The direct baseline
    has no fit parameters. The NN training seed is not sweepable (it would collide with
    the spec's ``seed``).
    """
    from drake_teleop.mappings import (
        FlowMapping,
        IterativeMapping,
    )

    out: dict[str, dict[str, object]] = {"direct": {}}
    for method, fit in (("iterative", IterativeMapping.fit), ("nn", FlowMapping.fit)):
        out[method] = {
            name: p.default
            for name, p in inspect.signature(fit).parameters.items()
            if name not in _NOT_FIT_PARAMS and p.kind is p.POSITIONAL_OR_KEYWORD
        }
    return out


class _RaisingParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that raises :class:`SweepSpecError` instead of exiting."""

    def error(self, message):  # noqa: D102 - argparse's hook
        raise SweepSpecError(message)


def valve_parser() -> argparse.ArgumentParser:
    """The ``drake-teleop valve`` parser, raising instead of exiting on a bad value."""
    from drake_teleop.cli import valve as valve_command

    parser = _RaisingParser(prog="drake-teleop valve", add_help=False)
    valve_command.add_arguments(parser)
    return parser


def valve_options() -> dict[str, argparse.Action]:
    """``{dest: action}`` of every sweepable ``drake-teleop valve`` option."""
    return {
        a.dest: a
        for a in valve_parser()._actions
        if a.option_strings and a.dest not in _NOT_SWEEPABLE
    }


def option_argv(dest: str, value, action: argparse.Action) -> list[str]:
    """The command-line words that set the valve option ``dest`` to ``value``."""
    flag = max(action.option_strings, key=len)
    if action.nargs == 0:  # store_true / store_false
        if not isinstance(value, bool):
            raise SweepSpecError(f"grid: {dest} is a flag; its values must be true or false")
        return [flag] if value != action.default else []
    if isinstance(action, argparse._AppendAction):  # repeatable: a list repeats the flag
        values = value if isinstance(value, list) else [value]
        return [word for v in values for word in (flag, str(v))]
    values = value if isinstance(value, list) else [value]
    if action.nargs is None and isinstance(value, list):
        raise SweepSpecError(f"grid: {dest} takes one value per grid point, got {value!r}")
    return [flag, *(str(v) for v in values)]


def _check_fit_value(method: str, name: str, value, default) -> None:
    where = f"grid: {name} (a {method} fit parameter)"
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise SweepSpecError(f"{where} must be true or false, got {value!r}")
        return
    if isinstance(default, tuple | list):
        if (
            not isinstance(value, list)
            or len(value) != len(default)
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        ):
            raise SweepSpecError(f"{where} must be a list of {len(default)} numbers, got {value!r}")
        if not all(math.isfinite(v) and v >= 0 for v in value):
            raise SweepSpecError(f"{where} must be finite and >= 0, got {value!r}")
        return
    integer = isinstance(default, int) or (default is None and name in ("max_steps", "patience"))
    if integer:
        if not isinstance(value, int) or isinstance(value, bool):
            raise SweepSpecError(f"{where} must be an integer, got {value!r}")
    elif not isinstance(value, int | float) or isinstance(value, bool):
        raise SweepSpecError(f"{where} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise SweepSpecError(f"{where} must be finite, got {value!r}")
    lo, hi, lo_open, hi_open = _FIT_RANGES.get(name, (None, None, True, True))
    if lo is not None and (value < lo or (lo_open and value == lo)):
        raise SweepSpecError(f"{where} must be {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and (value > hi or (hi_open and value == hi)):
        raise SweepSpecError(f"{where} must be {'<' if hi_open else '<='} {hi}, got {value!r}")


@dataclass
class SweepSpec:
    """A checked sweep spec.

    Attributes:
        name: the study's name.
        scenes: shipped scene names or YAML paths (relative paths resolved against the
            spec file's folder).
        methods: a subset of :data:`~drake_teleop.tasks.valve.fits.METHODS`.
        trials: trials per method and grid point; trial ``k`` has the parameters that
            ``drake-teleop valve --trials <trials> --seed <seed>`` gives its trial ``k``.
        seed: the seed the trials derive from.
        valves: turn the first ``valves`` valves (``None``: all).
        grid: ``{key: [values]}``; a key is a fit parameter or a valve option (its dest).
        fit_keys: ``{method: [grid keys that are its fit parameters]}``.
        option_keys: the grid keys that are valve options.
    """

    name: str
    scenes: list[str]
    methods: list[str]
    trials: int = 1
    seed: int = 0
    valves: int | None = None
    grid: dict[str, list] = field(default_factory=dict)
    fit_keys: dict[str, list[str]] = field(default_factory=dict)
    option_keys: list[str] = field(default_factory=list)

    def points(self, method: str) -> list[dict]:
        """The grid points ``method`` runs: the product over the keys that apply to it
        (a fit parameter of another method collapses), in spec order."""
        keys = [k for k in self.grid if k in self.option_keys or k in self.fit_keys[method]]
        return [
            dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(self.grid[k] for k in keys))
        ]

    def as_dict(self) -> dict:
        """The spec as its YAML would state it (scenes as resolved)."""
        return {
            "name": self.name,
            "scene": list(self.scenes),
            "methods": list(self.methods),
            "trials": self.trials,
            "seed": self.seed,
            "valves": self.valves,
            "grid": {k: list(v) for k, v in self.grid.items()},
        }


def _int(value, key: str, low: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise SweepSpecError(f"{key} must be an integer >= {low}, got {value!r}")
    return value


def check_spec(raw, *, base: Path | None = None, where: str = "sweep spec") -> SweepSpec:
    """Check a spec given as plain data (what YAML gives) and return it typed.

    Raises:
        SweepSpecError: one line naming the first bad key or value.
    """
    from drake_teleop.tasks.valve import scene as valve_scene

    if not isinstance(raw, dict):
        raise SweepSpecError(f"{where}: expected a mapping of keys {list(SPEC_KEYS)}")
    unknown = sorted(set(raw) - set(SPEC_KEYS))
    if unknown:
        raise SweepSpecError(f"{where}: unknown key {unknown[0]!r}; allowed: {list(SPEC_KEYS)}")
    name = raw.get("name", "sweep")
    if not isinstance(name, str) or not name or "/" in name:
        raise SweepSpecError(f"name must be a non-empty string without '/', got {name!r}")
    scenes = raw.get("scene", "default")
    scenes = [scenes] if isinstance(scenes, str) else scenes
    if not isinstance(scenes, list) or not scenes or not all(isinstance(s, str) for s in scenes):
        raise SweepSpecError(
            f"scene must be a scene name, a YAML path or a list of them, got {scenes!r}"
        )
    resolved = []
    for s in scenes:
        path = Path(s)
        if path.suffix in (".yaml", ".yml") and not path.is_absolute() and base is not None:
            path = base / path
        ref = str(path) if path.suffix in (".yaml", ".yml") else s
        try:
            scene = valve_scene.load_scene(ref)
        except valve_scene.SceneError as e:
            raise SweepSpecError(f"scene {s!r}: {e}") from None
        resolved.append((ref, scene))
    methods = raw.get("methods", list(METHODS))
    methods = [methods] if isinstance(methods, str) else methods
    if not isinstance(methods, list) or not methods:
        raise SweepSpecError(
            f"methods must be a non-empty list of {list(METHODS)}, got {methods!r}"
        )
    for m in methods:
        if m not in METHODS:
            raise SweepSpecError(f"methods: unknown method {m!r}; choose from {list(METHODS)}")
    if len(set(methods)) != len(methods):
        raise SweepSpecError(f"methods lists a method twice: {methods}")
    trials = _int(raw.get("trials", 1), "trials", 1)
    seed = _int(raw.get("seed", 0), "seed", 0)
    valves = raw.get("valves")
    if valves is not None:
        valves = _int(valves, "valves", 1)
        for ref, scene in resolved:
            if valves > len(scene.local.valves):
                raise SweepSpecError(
                    f"valves: {valves} but scene {ref!r} has {len(scene.local.valves)} valves"
                )
    grid = raw.get("grid") or {}
    if not isinstance(grid, dict):
        raise SweepSpecError(f"grid must be a mapping of key -> list of values, got {grid!r}")
    fits = fit_parameters()
    options = valve_options()
    fit_keys = {m: [] for m in METHODS}
    option_keys = []
    parser = valve_parser()
    for key, values in grid.items():
        if not isinstance(key, str):
            raise SweepSpecError(f"grid: key {key!r} must be a name")
        if not isinstance(values, list) or not values:
            raise SweepSpecError(f"grid: {key} must be a non-empty list of values, got {values!r}")
        if key in _NOT_SWEEPABLE:
            raise SweepSpecError(f"grid: {key} cannot be swept: {_NOT_SWEEPABLE[key]}")
        owners = [m for m in METHODS if key in fits[m]]
        if owners:
            for m in owners:
                for v in values:
                    _check_fit_value(m, key, v, fits[m][key])
                fit_keys[m].append(key)
        elif key in options:
            option_keys.append(key)
            for v in values:
                argv = option_argv(key, v, options[key])
                try:
                    args = parser.parse_args(argv)
                except SweepSpecError as e:
                    raise SweepSpecError(f"grid: {key} = {v!r}: {e}") from None
                _check_valve_args(args, f"grid: {key} = {v!r}")
        else:
            known = sorted({k for m in METHODS for k in fits[m]} | set(options))
            raise SweepSpecError(
                f"grid: unknown key {key!r}: not a fit parameter or valve option; known: {known}"
            )
        if len({repr(v) for v in values}) != len(values):
            raise SweepSpecError(f"grid: {key} lists a value twice: {values}")
    _check_robots_fit_scenes(grid, options, parser, resolved)
    return SweepSpec(
        name=name,
        scenes=[ref for ref, _ in resolved],
        methods=methods,
        trials=trials,
        seed=seed,
        valves=valves,
        grid=dict(grid),
        fit_keys={m: fit_keys[m] for m in METHODS},
        option_keys=option_keys,
    )


def _check_robots_fit_scenes(grid, options, parser, scenes) -> None:
    """Every scene's grasps lie in the workspace of every robot the grid puts there."""
    from drake_teleop.cli import valve as valve_command
    from drake_teleop.tasks.valve import scene as valve_scene

    keys = [k for k in ("local_robot", "remote_robot") if k in grid]
    if not keys:
        return
    for combo in itertools.product(*(grid[k] for k in keys)):
        argv = [w for k, v in zip(keys, combo, strict=True) for w in option_argv(k, v, options[k])]
        robots = valve_command.experiment_options(parser.parse_args(argv))["robots"]
        for ref, scene in scenes:
            try:
                valve_scene.check_scene(scene, robots)
            except valve_scene.SceneError as e:
                point = dict(zip(keys, combo, strict=True))
                raise SweepSpecError(f"grid {point}: scene {ref!r}: {e}") from None


def _check_valve_args(args: argparse.Namespace, where: str) -> None:
    """The valve command's own checks of its options, so a sweep refuses what ``valve``
    would refuse, before any trial runs."""
    from drake_teleop.cli import valve as valve_command

    try:
        valve_command.check_options(args)
    except ValueError as e:
        raise SweepSpecError(f"{where}: {e}") from None


def load_sweep_spec(path) -> SweepSpec:
    """Read and check a spec file.

    Raises:
        SweepSpecError: unreadable file, not YAML, or a bad key or value (one line).
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise SweepSpecError(f"no sweep spec at {path}")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        first = str(e).strip().splitlines()[0]
        raise SweepSpecError(f"{path} is not valid YAML: {first}") from None
    try:
        return check_spec(raw, base=path.parent, where=str(path))
    except SweepSpecError as e:
        msg = str(e)
        raise SweepSpecError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None


__all__ = [
    "SPEC_KEYS",
    "SweepSpec",
    "SweepSpecError",
    "check_spec",
    "fit_parameters",
    "load_sweep_spec",
    "option_argv",
    "valve_options",
    "valve_parser",
]
