"""The spec of a study: ``drake-teleop sweep SPEC.yaml`` (see :mod:`.sweep`).

A spec names the task(s) (``task:``, a shipped task's name or a task file; the older
``scene:`` names valve scenes), the methods, the trials per method and grid point, the
seed the trials derive from, how many valves to turn, and a grid. A valve task runs
through the valve experiment exactly as its scene does (``task: valve_large`` is
``scene: large``); a pick-and-place task (``pick_place``, ``peg_in_hole``) through the
pick-and-place runner (:mod:`drake_teleop.tasks.pick.trials`), whose grid takes only
:data:`~.grid_keys.PICK_GRID` (one sweep runs one runner). A valve sweep's grid is a
Cartesian product of fields of the valve experiment's config
(:class:`~drake_teleop.tasks.valve.experiment_config.ValveExperimentConfig`), each key a
path in it (``fit.iterative.mu``, ``link.channel.delay_s``, ``operator.kind``).
:func:`load_sweep_spec` checks all of it against the config's dataclasses and checks and
raises :class:`SweepSpecError` with one line naming the key, before any trial runs.

Grid keys are checked by :mod:`.grid_keys`: keys of older specs, the ``drake-teleop
valve`` options' long names with underscores and the bare names of fit settings, are
aliases (:data:`~.grid_keys.ALIASES`): ``delay_ms`` sets ``link.channel.delay_s`` (in ms,
as the option), ``mu`` sets ``fit.iterative.mu``, ``position_tolerance`` both fits'
tolerance.

The spec is read as plain YAML and checked here rather than with ``yaml_load_typed``: its
grid holds lists of values of mixed types, keyed by paths.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from pathlib import Path

from drake_teleop.common.config_io import load_yaml_data, read_yaml_text
from drake_teleop.common.errors import InputError
from drake_teleop.common.plan import Plan, check_plan
from drake_teleop.sweep.grid_keys import (
    ALIASES,
    CONFIG_PATHS,
    PICK_GRID,
    GridKey,
    PickGridKey,
    SweepSpecError,
    check_pick_value,
    grid_key,
    pick_grid_key,
)
from drake_teleop.tasks.pick import trials as pick_trials
from drake_teleop.tasks.runner_choice import task_runner
from drake_teleop.tasks.schema import load_task, task_path
from drake_teleop.tasks.schema.config import TaskError
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.config_checks import validate_config
from drake_teleop.tasks.valve.experiment import load_experiment
from drake_teleop.tasks.valve.experiment_config import (
    OutputConfig,
    SceneChoiceConfig,
    ValveExperimentConfig,
)
from drake_teleop.tasks.valve.fits import METHODS
from drake_teleop.tasks.valve.scene.config import SceneError

#: Top-level keys of a spec and what they hold.
SPEC_KEYS = ("name", "task", "scene", "methods", "trials", "seed", "valves", "grid")


@dataclass
class SweepSpec:
    """A checked sweep spec.

    Attributes:
        name: the study's name.
        scenes: what the trials run on: a valve sweep's scene or valve task references
            (shipped names or YAML paths, relative paths resolved against the spec file's
            folder), a pick-and-place sweep's task references (the same).
        methods: a subset of :data:`~drake_teleop.tasks.valve.fits.METHODS`.
        trials: trials per method and grid point; trial ``k`` has the parameters that
            ``drake-teleop valve --trials <trials> --seed <seed>`` (``drake-teleop run
            TASK``) gives its trial ``k``.
        seed: the seed the trials derive from.
        valves: turn the first ``valves`` valves (``None``: all; valve sweeps only).
        grid: ``{key: [values]}`` as the spec states it; a key is a config path or an
            alias (:data:`ALIASES`), or for a pick-and-place sweep one of
            :data:`PICK_GRID`.
        keys: ``{key: GridKey | PickGridKey}``, what each grid key sets.
        runner: ``"valve"`` (the valve experiment) or ``"pick"`` (the pick-and-place
            runner), one of :data:`~drake_teleop.tasks.runner_choice.RUNNERS`.
    """

    name: str
    scenes: list[str]
    methods: list[str]
    trials: int = 1
    seed: int = 0
    valves: int | None = None
    grid: dict[str, list] = field(default_factory=dict)
    keys: dict[str, GridKey | PickGridKey] = field(default_factory=dict)
    runner: str = "valve"

    def points(self, method: str) -> list[dict]:
        """The grid points ``method`` runs: the product over the keys that apply to it
        (a fit setting of another method collapses), in spec order."""
        keys = [k for k in self.grid if self.keys[k].applies_to(method)]
        return [
            dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(self.grid[k] for k in keys))
        ]

    def config(self, scene: str, method: str, point: dict) -> ValveExperimentConfig:
        """The config of ``method``'s trials at grid ``point`` on ``scene`` (no plots;
        the output folder is the trial's, set when it runs). Valve sweeps only."""
        if self.runner != "valve":
            raise ValueError(f"a {self.runner} sweep's trials have no valve config")
        config = ValveExperimentConfig(
            scene=SceneChoiceConfig(name=scene, valves=self.valves),
            methods=[method],
            trials=self.trials,
            seed=self.seed,
            output=OutputConfig(plots=False),
        )
        for key, value in point.items():
            self.keys[key].set(config, value)
        return config

    def pick_trial(self, point: dict, k: int) -> pick_trials.TaskTrialParams:
        """Trial ``k`` of a pick-and-place sweep at grid ``point``: the trial ``drake-teleop
        run TASK --trials <trials> --seed <seed>`` gives its trial ``k``, its operator
        scales multiplied by the point's."""
        if self.runner != "pick":
            raise ValueError("a valve sweep's trials are valve configs (config)")
        # Trial k is the same for any count, so only the first k + 1 are drawn.
        trial = pick_trials.sample_task_trials(k + 1, self.seed)[k]
        for key, value in point.items():
            self.keys[key].set(trial, value)
        return trial

    def as_dict(self) -> dict:
        """The spec as its YAML would state it (scenes or tasks as resolved; a valve task
        as its scene, so that ``task:`` and ``scene:`` naming it are the same sweep)."""
        head = {"name": self.name}
        if self.runner == "valve":
            head |= {"scene": list(self.scenes)}
        else:
            head |= {"task": list(self.scenes)}
        tail = {
            "methods": list(self.methods),
            "trials": self.trials,
            "seed": self.seed,
        }
        if self.runner == "valve":
            tail["valves"] = self.valves
        return {**head, **tail, "grid": {k: list(v) for k, v in self.grid.items()}}


def _int(value, key: str, low: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise SweepSpecError(f"{key} must be an integer >= {low}, got {value!r}")
    return value


def check_spec(
    raw, *, base: Path | None = None, where: str = "sweep spec", limits: bool = True
) -> SweepSpec:
    """Check a spec given as plain data (what YAML gives) and return it typed.

    With ``limits``, a spec whose plan (:func:`sweep_plan`) is past
    :data:`SWEEP_LIMIT_SIMULATED_S` is refused before its grid points are enumerated.

    Raises:
        SweepSpecError: one line naming the first bad key or value.
    """
    if not isinstance(raw, dict):
        raise SweepSpecError(f"{where}: expected a mapping of keys {list(SPEC_KEYS)}")
    unknown = sorted(set(raw) - set(SPEC_KEYS))
    if unknown:
        raise SweepSpecError(f"{where}: unknown key {unknown[0]!r}; allowed: {list(SPEC_KEYS)}")
    name = raw.get("name", "sweep")
    if not isinstance(name, str) or not name or "/" in name:
        raise SweepSpecError(f"name must be a non-empty string without '/', got {name!r}")
    if "task" in raw and "scene" in raw:
        raise SweepSpecError(
            "task and scene both given: give one (task: a task's name or file, or a list; "
            "scene: the valve scenes of older specs)"
        )
    if "task" in raw:
        runner, resolved = _resolve_tasks(raw["task"], base)
    else:
        runner, resolved = "valve", _resolve_scenes(raw.get("scene", "default"), base)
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
    if valves is not None and runner == "pick":
        raise SweepSpecError(
            f"valves: {resolved[0][0]!r} is a pick-and-place task, which turns no valves"
        )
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
    keys = {}
    for key, values in grid.items():
        gk = grid_key(key) if runner == "valve" else pick_grid_key(key, resolved[0][0])
        if not isinstance(values, list) or not values:
            raise SweepSpecError(f"grid: {key} must be a non-empty list of values, got {values!r}")
        for v in values:  # each value alone, for a message that names it
            if runner == "pick":
                check_pick_value(key, v)
                continue
            config = ValveExperimentConfig()
            try:
                gk.set(config, v)
                validate_config(config)
            except InputError as e:
                raise SweepSpecError(f"grid: {key} = {v!r}: {e}") from None
        if len({repr(v) for v in values}) != len(values):
            raise SweepSpecError(f"grid: {key} lists a value twice: {values}")
        keys[key] = gk
    spec = SweepSpec(
        name=name,
        scenes=[ref for ref, _ in resolved],
        methods=methods,
        trials=trials,
        seed=seed,
        valves=valves,
        grid=dict(grid),
        keys=keys,
        runner=runner,
    )
    if limits:
        try:
            check_plan(sweep_plan(spec, resolved))
        except InputError as e:
            raise SweepSpecError(str(e)) from None
    if runner == "valve":
        _check_points(spec, resolved)
    return spec


def _refs(value, key: str, what: str) -> list[str]:
    refs = [value] if isinstance(value, str) else value
    if not isinstance(refs, list) or not refs or not all(isinstance(r, str) for r in refs):
        raise SweepSpecError(f"{key} must be {what}, a YAML path or a list of them, got {value!r}")
    return refs


def _relative_to(ref: str, base: Path | None) -> str:
    """A YAML path relative to the spec file's folder; a name as it is."""
    path = Path(ref)
    if path.suffix not in (".yaml", ".yml"):
        return ref
    if not path.is_absolute() and base is not None:
        path = base / path
    return str(path)


def _resolve_scenes(value, base: Path | None) -> list[tuple[str, object]]:
    """``scene:``'s ``(ref, scene)`` pairs: valve scenes, or valve tasks as their scenes."""
    resolved = []
    for s in _refs(value, "scene", "a scene name"):
        ref = _relative_to(s, base)
        try:
            scene = valve_scene.load_scene(ref)
        except SceneError as e:
            hint = ""
            try:
                pick_trials.check_runnable(load_task(task_path(ref)))
                hint = " (a pick-and-place task: give it as task:)"
            except TaskError:
                pass
            raise SweepSpecError(f"scene {s!r}: {e}{hint}") from None
        resolved.append((ref, scene))
    return resolved


def _resolve_tasks(value, base: Path | None) -> tuple[str, list[tuple[str, object]]]:
    """``task:``'s runner and ``(ref, what it runs)`` pairs: a valve task's scene
    reference and scene, or a pick-and-place task's reference and ``(task, file)``.

    Raises:
        SweepSpecError: an unknown task, a bad task file, a task neither runner takes, or
            valve and pick-and-place tasks in one sweep.
    """
    resolved = []
    runners = {}
    for t in _refs(value, "task", "a task name"):
        ref = _relative_to(t, base)
        try:
            path = task_path(ref)
            task = load_task(path)
        except TaskError as e:
            raise SweepSpecError(f"task {t!r}: {e}") from None
        try:
            runner = task_runner(task)
        except TaskError as e:
            raise SweepSpecError(f"task {t!r}: {e}") from None
        if runner == "pick":
            runners.setdefault("pick", t)
            resolved.append((ref, (task, path)))
            continue
        # A shipped valve task is named as it is; a scene of the same name would take its
        # place in load_scene, so such a task goes by its file.
        scene_ref = str(path) if ref in valve_scene.scene_names() else ref
        try:
            scene = valve_scene.load_scene(scene_ref)
        except SceneError as e:
            raise SweepSpecError(f"task {t!r}: {e}") from None
        runners.setdefault("valve", t)
        resolved.append((scene_ref, scene))
    if len(runners) > 1:
        raise SweepSpecError(
            f"task: {runners['valve']!r} is a valve task and {runners['pick']!r} a "
            "pick-and-place task: one sweep runs one runner (give each its own spec)"
        )
    return next(iter(runners)), resolved


#: The most simulated seconds of trials a sweep plans without --no-limits: ~116 days of
#: one core (12 days on 10 workers), 10 times a valve run's limit and over 50 times the
#: shipped studies' largest.
SWEEP_LIMIT_SIMULATED_S = 1e7


def planned_trials(spec: SweepSpec) -> int:
    """How many trials ``spec`` runs, counted without enumerating its grid."""
    per_scene = 0
    for method in spec.methods:
        points = 1
        for key, values in spec.grid.items():
            if spec.keys[key].applies_to(method):
                points *= len(values)
        per_scene += points
    return per_scene * spec.trials * len(spec.scenes)


def sweep_plan(spec: SweepSpec, scenes=None, workers: int = 1) -> Plan:
    """The plan of ``spec`` run on ``workers`` workers (``scenes``: its ``(ref, scene)``
    pairs, for a valve sweep's valve counts; default: loaded from its references)."""
    grid = " x ".join(f"{len(v)} {k}" for k, v in spec.grid.items())
    what = (
        f"{len(spec.scenes)} {'scene' if spec.runner == 'valve' else 'task'}(s) x "
        f"{len(spec.methods)} method(s)"
        + (f" x grid ({grid})" if grid else "")
        + f" x trials {spec.trials}"
    )
    if spec.runner == "pick":
        return _pick_plan(spec, what, workers)
    if scenes is None:
        scenes = [(ref, valve_scene.load_scene(ref)) for ref in spec.scenes]
    valves = max(spec.valves or len(scene.local.valves) for _, scene in scenes)
    return valve_trials.trials_plan(
        what,
        planned_trials(spec),
        valves,
        limit=SWEEP_LIMIT_SIMULATED_S,
        why="about 116 days of one core",
        workers=workers,
    )


def _pick_plan(spec: SweepSpec, what: str, workers: int) -> Plan:
    """A pick-and-place sweep's plan: each task's nominal simulated time per trial
    (:func:`~drake_teleop.tasks.pick_trials.trials_plan`) times its trials."""
    per_task = planned_trials(spec) // len(spec.scenes)
    simulated = 0.0
    for ref in spec.scenes:
        path = task_path(ref)
        simulated += pick_trials.trials_plan(load_task(path), what, per_task, path.parent).amount
    rate = pick_trials.WALL_S_PER_SIMULATED_S
    per_worker = f" on {workers} workers" if workers > 1 else ""
    return Plan(
        what=f"{what} = {planned_trials(spec):,} pick-and-place trial(s)",
        amount=simulated,
        unit="simulated s",
        limit=SWEEP_LIMIT_SIMULATED_S,
        why="about 116 days of one core",
        wall_s=simulated * rate / max(1, workers),
        rate=f"at ~{rate:g} wall s per simulated s{per_worker}, plus the fits",
    )


def _check_points(spec: SweepSpec, scenes) -> None:
    """Every grid point's whole config, on every scene: the values together (a loss rate
    with a burst length) and the robots against the scene."""
    checked = set()
    for ref, scene in scenes:
        for method in spec.methods:
            for point in spec.points(method):
                config = spec.config(ref, method, point)
                key = repr(dataclasses.replace(config, methods=[]))
                if key in checked:
                    continue
                checked.add(key)
                try:
                    load_experiment(config, scene)
                except InputError as e:
                    raise SweepSpecError(f"grid {point}: scene {ref!r}: {e}") from None


def load_sweep_spec(path, *, limits: bool = True) -> SweepSpec:
    """Read and check a spec file (``limits``: refuse a plan past the sweep's limit).

    Raises:
        SweepSpecError: unreadable file, not YAML, or a bad key or value (one line).
    """
    path = Path(path)
    if not path.is_file():
        raise SweepSpecError(f"no sweep spec at {path}")
    # Syntax errors with their line, duplicate keys with both lines.
    text = read_yaml_text(path, what="sweep spec", error=SweepSpecError)
    raw = load_yaml_data(text, str(path), what="sweep spec", error=SweepSpecError)
    try:
        return check_spec(raw, base=path.parent, where=str(path), limits=limits)
    except SweepSpecError as e:
        msg = str(e)
        raise SweepSpecError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None


__all__ = [
    "ALIASES",
    "CONFIG_PATHS",
    "PICK_GRID",
    "SPEC_KEYS",
    "GridKey",
    "PickGridKey",
    "SweepSpec",
    "SweepSpecError",
    "check_spec",
    "grid_key",
    "load_sweep_spec",
    "pick_grid_key",
    "planned_trials",
    "sweep_plan",
]
