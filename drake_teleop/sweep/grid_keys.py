"""The keys of a sweep's grid: what each sets in a trial.

A valve sweep's grid key is a path in the valve experiment's config
(:class:`~drake_teleop.tasks.valve.experiment_config.ValveExperimentConfig`:
``fit.iterative.mu``, ``link.channel.delay_s``) or an older spec's alias of one
(:data:`ALIASES`), checked by :func:`grid_key` (:class:`GridKey`); a pick-and-place
sweep's one of :data:`PICK_GRID`, checked by :func:`pick_grid_key` (:class:`PickGridKey`).
Each check raises :class:`SweepSpecError` in one line naming the key.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

from drake_teleop.common.config_paths import leaf_paths, nearest_paths, set_path
from drake_teleop.common.errors import InputError
from drake_teleop.tasks.pick import trials as pick_trials
from drake_teleop.tasks.valve.experiment_config import (
    OPTIONS,
    IterativeFitConfig,
    NNFitConfig,
    ValveExperimentConfig,
)

__all__ = [
    "ALIASES",
    "CONFIG_PATHS",
    "PICK_GRID",
    "GridKey",
    "PickGridKey",
    "SweepSpecError",
    "check_pick_value",
    "grid_key",
    "pick_grid_key",
]

#: The grid keys of a pick-and-place sweep and what each multiplies in every trial (the
#: runner takes the operator's speed and stiffness; the valve experiment's config paths
#: are not its).
PICK_GRID = {
    "operator.speed_scale": "the operator's speed (> 1 is faster; each trial's drawn "
    "speed scale times it)",
    "operator.stiffness_scale": "the operator's hand stiffness (each trial's drawn "
    "stiffness scale times it; damping by its square root)",
}

#: Config paths (or their prefixes, ending in ``.``) a grid cannot vary: the spec's top
#: level sets them, or they concern one interactive run rather than a trial.
_NOT_SWEEPABLE_PATHS = {
    "methods": "use the top-level 'methods'",
    "trials": "use the top-level 'trials'",
    "seed": "use the top-level 'seed'",
    "scene.name": "use the top-level 'task' (a list sweeps tasks)",
    "scene.valves": "use the top-level 'valves'",
    "output.out": "the sweep writes each trial's folder itself",
    "output.force": "the sweep writes each trial's folder itself",
    "output.meshcat": "a sweep runs without a viewer",
    "output.plots": "a sweep's trials write no plots",
    "run.parallel_sides": "a sweep already keeps every core busy with its workers' trials",
    "interfaces.": "robots over LCM are one run's hardware, not a study axis",
    "record.": "use sweep --record (each trial records into its own folder's dataset)",
}

#: Old keys that name nothing to sweep.
_NOT_SWEEPABLE_NAMES = {
    "from_manifest": "a sweep reruns through its own results",
    "config": "a sweep builds each trial's config from its spec",
    "print_config": "not an option of a trial",
    "help": "not an option",
}


def _fit_aliases() -> dict[str, tuple[str, ...]]:
    """The bare fit-setting names of older specs: a name both fits have sets both."""
    names: dict[str, list[str]] = {}
    for section, cls in (("iterative", IterativeFitConfig), ("nn", NNFitConfig)):
        for f in dataclasses.fields(cls):
            if f.name != "seed":  # it would collide with the spec's top-level seed
                names.setdefault(f.name, []).append(f"fit.{section}.{f.name}")
    return {name: tuple(paths) for name, paths in names.items()}


#: Keys of older specs -> ``(config paths, conversion)``: every ``drake-teleop valve``
#: option by its long name with underscores (its value as the option takes it:
#: ``delay_ms`` in ms, ``no_cache: true``), and the fit settings by bare name.
ALIASES: dict[str, tuple[tuple[str, ...], object]] = {
    **{name: (paths, None) for name, paths in _fit_aliases().items()},
    **{dest: (o.paths, o.to_config) for dest, o in OPTIONS.items()},
}

#: Every config path a grid key may name.
CONFIG_PATHS = leaf_paths(ValveExperimentConfig)


class SweepSpecError(InputError):
    """A sweep spec (or a command-line value for it) is malformed: one line, naming it."""


@dataclass(frozen=True)
class GridKey:
    """What one grid key sets.

    Attributes:
        paths: the config paths it sets.
        to_config: the spec's value -> the paths' value (an alias's conversion; ``None``:
            as it is).
    """

    paths: tuple[str, ...]
    to_config: object = None

    def applies_to(self, method: str) -> bool:
        """Whether the key changes a trial of ``method`` (a fit's settings change only that
        method's trials)."""
        for path in self.paths:
            section = path.split(".")[1] if path.startswith("fit.") else None
            if section is None or section.split("_")[0] == method:
                return True
        return False

    def set(self, config: ValveExperimentConfig, value) -> None:
        """Sets the key's paths in ``config`` (in place) to ``value``."""
        v = value if self.to_config is None else self.to_config(value)
        for path in self.paths:
            set_path(config, path, copy.deepcopy(v))


@dataclass(frozen=True)
class PickGridKey:
    """What one grid key of a pick-and-place sweep sets (:data:`PICK_GRID`).

    Attributes:
        name: the key, one of :data:`PICK_GRID`.
    """

    name: str

    def applies_to(self, method: str) -> bool:
        """Every method's trials have an operator."""
        return True

    def set(self, trial: pick_trials.TaskTrialParams, value) -> None:
        """Multiplies ``trial``'s (in place) operator scale by ``value``."""
        field_name = "operator_" + self.name.split(".", 1)[1]
        setattr(trial, field_name, getattr(trial, field_name) * float(value))


def pick_grid_key(key, task: str) -> PickGridKey:
    """The :class:`PickGridKey` a pick-and-place sweep's grid key names.

    Raises:
        SweepSpecError: not one of :data:`PICK_GRID` (the key named, and ``task``).
    """
    if key not in PICK_GRID:
        raise SweepSpecError(
            f"grid: {key} cannot be swept with the pick-and-place task {task!r}: its runner "
            f"takes only {', '.join(PICK_GRID)} (the valve experiment's config paths are "
            "the valve runner's)"
        )
    return PickGridKey(key)


def check_pick_value(key: str, value) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value <= 0:
        raise SweepSpecError(f"grid: {key} = {value!r}: must be a finite number > 0")


def _not_sweepable(path: str) -> str | None:
    for prefix, why in _NOT_SWEEPABLE_PATHS.items():
        if path == prefix or (prefix.endswith(".") and path.startswith(prefix)):
            return why
    return None


def grid_key(key) -> GridKey:
    """The :class:`GridKey` a spec's grid key names.

    Raises:
        SweepSpecError: not a config path or an alias (naming the nearest paths), or a
            path a sweep cannot vary.
    """
    if not isinstance(key, str):
        raise SweepSpecError(f"grid: key {key!r} must be a config path")
    if key in _NOT_SWEEPABLE_NAMES:
        raise SweepSpecError(f"grid: {key} cannot be swept: {_NOT_SWEEPABLE_NAMES[key]}")
    if key in CONFIG_PATHS:
        gk = GridKey((key,))
    elif key in ALIASES:
        gk = GridKey(*ALIASES[key])
    else:
        near = nearest_paths(key, CONFIG_PATHS)
        raise SweepSpecError(
            f"grid: unknown key {key!r}: not a path of the valve experiment's config; "
            f"nearest: {', '.join(near)}"
        )
    for path in gk.paths:
        why = _not_sweepable(path)
        if why is not None:
            raise SweepSpecError(f"grid: {key} cannot be swept: {why}")
    return gk
