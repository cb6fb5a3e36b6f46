"""Checks of a task: what no runner could make sense of, named by its field path.

:func:`check_task` refuses, with a :class:`~drake_teleop.tasks.schema.config.TaskError` whose
one-line message starts with the field's path (``remote.objects[2].pose.xyz``), unknown
kinds, bad numbers, names that do not resolve (a frame on an object that does not exist, a
step aiming at a frame one side lacks), fields given where they have no meaning, and model
files that are not there. What a particular runner cannot do (the valve runner turns valves
only) is for its own converter to refuse.
"""

from pathlib import Path

import numpy as np

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.tasks.schema.config import (
    EVENT_SIDES,
    MODEL_KINDS,
    OBJECT_KINDS,
    STEP_KINDS,
    SUCCESS_CHECKS,
    VALVE_FIT_POINTS,
    ModelConfig,
    SideConfig,
    TaskConfig,
    TaskError,
    valve_grasp_frame,
)
from drake_teleop.tasks.schema.model_files import inspect_model

__all__ = ["MAX_COORDINATE_M", "MODEL_SUFFIXES", "check_task"]

#: The largest coordinate (m) of a pose in a task: a task stands within a robot's reach, and
#: a coordinate past this is a typo.
MAX_COORDINATE_M = 100.0
#: The model files a ``file`` model may name.
MODEL_SUFFIXES = (".sdf", ".urdf", ".obj")

#: The fields each model kind takes (besides ``kind``).
_MODEL_FIELDS = {
    "box": ("size", "mass_kg", "colour"),
    "cylinder": ("size", "mass_kg", "colour"),
    "sphere": ("size", "mass_kg", "colour"),
    "file": ("path",),
    "valve": ("handle_deg",),
}
_SIZE_LENGTH = {"box": 3, "cylinder": 2, "sphere": 1}
_SIZE_WORDS = {"box": "[x, y, z]", "cylinder": "[radius, length]", "sphere": "[radius]"}

#: The fields each plan step takes (besides ``step``), and those it needs.
_STEP_FIELDS = {
    "reach": (("frame", "offset"), ("frame",)),
    "grasp": (("object",), ()),
    "lift": (("height_m",), ("height_m",)),
    "carry": (("frame", "offset"), ("frame",)),
    "place": (("frame", "offset"), ("frame",)),
    "release": ((), ()),
    "turn": (("object", "degrees"), ("object", "degrees")),
    "via": (("local", "remote"), ("local", "remote")),
    "wait": (("duration_s",), ("duration_s",)),
}
_ALL_STEP_FIELDS = ("frame", "offset", "object", "degrees", "height_m", "local", "remote")
_ALL_STEP_FIELDS += ("duration_s",)

#: The fields each success check takes (besides ``check`` and ``side``), and those it needs.
_SUCCESS_FIELDS = {
    "at_frame": (
        ("object", "frame", "distance_m", "angle_deg"),
        ("object", "frame", "distance_m", "angle_deg"),
    ),
    "turned": (("object", "at_least_deg"), ("object", "at_least_deg")),
    "upright": (("object", "angle_deg"), ("object", "angle_deg")),
    "not_dropped": ((), ()),
}
_ALL_SUCCESS_FIELDS = ("object", "frame", "distance_m", "angle_deg", "at_least_deg")


def _finite(values, n: int | None = None) -> bool:
    try:
        v = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        return False
    return v.ndim == 1 and (n is None or v.shape == (n,)) and bool(np.isfinite(v).all())


def check_pose(p: PoseConfig, what: str) -> None:
    """3 finite numbers each in ``xyz`` and ``rpy_deg``, within :data:`MAX_COORDINATE_M`."""
    for name in ("xyz", "rpy_deg"):
        if not _finite(getattr(p, name), 3):
            raise TaskError(f"{what}.{name} must be 3 finite numbers; got {getattr(p, name)}")
    if np.abs(p.xyz).max() > MAX_COORDINATE_M:
        raise TaskError(
            f"{what}.xyz must lie within {MAX_COORDINATE_M:g} m of the origin in each "
            f"coordinate; got {p.xyz}"
        )


def _check_fields(obj, allowed, needed, all_fields, what: str, kind_words: str) -> None:
    for f in all_fields:
        value = getattr(obj, f)
        if value is not None and f not in allowed:
            raise TaskError(f"{what}.{f}: {kind_words} takes no {f}")
        if value is None and f in needed:
            raise TaskError(f"{what}.{f}: {kind_words} needs {f}")


def _check_model(m: ModelConfig, what: str, base: Path | None, object_kind: str):
    """Check one object's model; for a ``file`` model return what the file holds."""
    if m.kind not in MODEL_KINDS:
        raise TaskError(f"{what}.kind: unknown model kind {m.kind!r}; one of {list(MODEL_KINDS)}")
    allowed = _MODEL_FIELDS[m.kind]
    for f in ("size", "mass_kg", "colour", "path", "handle_deg"):
        if getattr(m, f) is not None and f not in allowed:
            raise TaskError(f"{what}.{f}: a {m.kind} model takes no {f}")
    if m.kind in _SIZE_LENGTH:
        n = _SIZE_LENGTH[m.kind]
        if m.size is None:
            raise TaskError(f"{what}.size: a {m.kind} model needs size {_SIZE_WORDS[m.kind]} (m)")
        if not _finite(m.size, n) or min(m.size) <= 0:
            raise TaskError(
                f"{what}.size must be {n} positive number(s) {_SIZE_WORDS[m.kind]} (m); "
                f"got {m.size}"
            )
        if m.mass_kg is not None and not m.mass_kg > 0:
            raise TaskError(f"{what}.mass_kg must be positive; got {m.mass_kg}")
        if object_kind == "free" and m.mass_kg is None:
            raise TaskError(f"{what}.mass_kg: a free object needs a mass")
        if m.colour is not None and (
            not _finite(m.colour, 4) or min(m.colour) < 0 or max(m.colour) > 1
        ):
            raise TaskError(f"{what}.colour must be 4 numbers (RGBA) in [0, 1]; got {m.colour}")
    elif m.kind == "file":
        _check_model_path(m.path, f"{what}.path")
        return inspect_model(m.path, what, base, free=object_kind == "free")
    elif m.kind == "valve":
        if object_kind == "free":
            raise TaskError(f"{what}: a valve is fixed to its parent or the world, not free")


def _check_model_path(path: str | None, what: str) -> None:
    if not path:
        raise TaskError(f"{what}: a file model needs a path (relative to the task file)")
    if Path(path).suffix.lower() not in MODEL_SUFFIXES:
        raise TaskError(f"{what}: a model file is one of {list(MODEL_SUFFIXES)}; got {path!r}")
    if path.startswith("package://"):
        name, _, rest = path[len("package://") :].partition("/")
        if not name or not rest:
            raise TaskError(f"{what}: a package URL is package://NAME/PATH; got {path!r}")
    elif "://" in path:
        raise TaskError(f"{what}: a path relative to the task file or package://; got {path!r}")


def _check_side(side: SideConfig, name: str, base: Path | None) -> None:
    check_pose(side.base, f"{name}.base")
    names: dict[str, int] = {}
    infos = {}
    for i, o in enumerate(side.objects):
        what = f"{name}.objects[{i}]"
        if not o.name:
            raise TaskError(f"{what}.name: every object needs a name")
        if o.name in names:
            raise TaskError(
                f"{what}.name: {o.name!r} is already the name of {name}.objects[{names[o.name]}]"
            )
        names[o.name] = i
        if o.kind not in OBJECT_KINDS:
            raise TaskError(f"{what}.kind must be one of {list(OBJECT_KINDS)}; got {o.kind!r}")
        infos[o.name] = _check_model(o.model, f"{what}.model", base, o.kind)
        check_pose(o.pose, f"{what}.pose")
    for i, o in enumerate(side.objects):
        if not o.parent:
            continue
        what = f"{name}.objects[{i}].parent"
        if o.parent not in names:
            raise TaskError(f"{what}: no object {o.parent!r} on the {name} side")
        # Follow the parents: a chain that comes back to the object has no root pose.
        seen, p = {o.name}, o.parent
        while p:
            if p in seen:
                raise TaskError(f"{what}: the parents of {o.name!r} form a loop")
            seen.add(p)
            p = side.objects[names[p]].parent
    valve_frames = {valve_grasp_frame(o.name) for o in side.objects if o.model.kind == "valve"}
    frames: dict[str, int] = {}
    for i, f in enumerate(side.frames):
        what = f"{name}.frames[{i}]"
        if not f.name:
            raise TaskError(f"{what}.name: every frame needs a name")
        if f.name in frames:
            raise TaskError(
                f"{what}.name: {f.name!r} is already the name of {name}.frames[{frames[f.name]}]"
            )
        if f.name in valve_frames:
            raise TaskError(
                f"{what}.name: {f.name!r} is the grasp frame the valve "
                f"{f.name.rsplit('.', 1)[0]!r} already carries"
            )
        frames[f.name] = i
        if f.object not in names:
            raise TaskError(
                f"{what}.object: no object {f.object!r} on the {name} side (objects: {list(names)})"
            )
        check_pose(f.pose, f"{what}.pose")
        if f.model_frame is not None:
            info = infos[f.object]
            if info is None:
                raise TaskError(
                    f"{what}.model_frame: {f.object!r} is not a file model; only a model "
                    "file has frames of its own"
                )
            if f.model_frame not in info.frames:
                raise TaskError(
                    f"{what}.model_frame: no frame {f.model_frame!r} in {info.path} "
                    f"(its frames: {sorted(info.frames)})"
                )


def _names(side: SideConfig) -> tuple[set, set]:
    """The object names and the frame names (the valves' grasp frames included) of a side."""
    frames = {f.name for f in side.frames}
    frames |= {valve_grasp_frame(o.name) for o in side.objects if o.model.kind == "valve"}
    return {o.name for o in side.objects}, frames


def _check_plan(task: TaskConfig) -> None:
    objects = {s: _names(getattr(task, s))[0] for s in EVENT_SIDES}
    frames = {s: _names(getattr(task, s))[1] for s in EVENT_SIDES}
    for i, s in enumerate(task.plan):
        what = f"plan[{i}]"
        if s.step not in STEP_KINDS:
            raise TaskError(f"{what}.step must be one of {list(STEP_KINDS)}; got {s.step!r}")
        allowed, needed = _STEP_FIELDS[s.step]
        _check_fields(s, allowed, needed, _ALL_STEP_FIELDS, what, f"a {s.step} step")
        if s.frame is not None:
            for side in EVENT_SIDES:
                if s.frame not in frames[side]:
                    raise TaskError(f"{what}.frame: no frame {s.frame!r} on the {side} side")
        if s.object is not None:
            for side in EVENT_SIDES:
                if s.object not in objects[side]:
                    raise TaskError(f"{what}.object: no object {s.object!r} on the {side} side")
        if s.offset is not None and not _finite(s.offset, 3):
            raise TaskError(f"{what}.offset must be 3 finite numbers (m); got {s.offset}")
        for f in ("local", "remote"):
            v = getattr(s, f)
            if v is not None and not _finite(v, 3):
                raise TaskError(f"{what}.{f} must be 3 finite numbers (m); got {v}")
        if s.step == "turn" and _model_kind(task, "local", s.object) != "valve":
            raise TaskError(f"{what}.object: {s.object!r} is not a valve (only valves turn)")
        for f in ("degrees", "height_m", "duration_s"):
            v = getattr(s, f)
            if v is not None and not np.isfinite(v):
                raise TaskError(f"{what}.{f} must be finite; got {v}")
        if s.height_m is not None and not s.height_m > 0:
            raise TaskError(f"{what}.height_m must be positive; got {s.height_m}")
        if s.duration_s is not None and not s.duration_s > 0:
            raise TaskError(f"{what}.duration_s must be positive; got {s.duration_s}")


def _model_kind(task: TaskConfig, side: str, name: str | None) -> str | None:
    for o in getattr(task, side).objects:
        if o.name == name:
            return o.model.kind
    return None


def _check_success(task: TaskConfig) -> None:
    for i, s in enumerate(task.success):
        what = f"success[{i}]"
        if s.check not in SUCCESS_CHECKS:
            raise TaskError(f"{what}.check must be one of {list(SUCCESS_CHECKS)}; got {s.check!r}")
        if s.side not in EVENT_SIDES:
            raise TaskError(f"{what}.side must be 'local' or 'remote'; got {s.side!r}")
        allowed, needed = _SUCCESS_FIELDS[s.check]
        article = "an" if s.check[0] in "aeiou" else "a"
        _check_fields(s, allowed, needed, _ALL_SUCCESS_FIELDS, what, f"{article} {s.check} check")
        objects, frames = _names(getattr(task, s.side))
        if s.object is not None and s.object not in objects:
            raise TaskError(f"{what}.object: no object {s.object!r} on the {s.side} side")
        if s.frame is not None and s.frame not in frames:
            raise TaskError(f"{what}.frame: no frame {s.frame!r} on the {s.side} side")
        if s.check == "turned" and _model_kind(task, s.side, s.object) != "valve":
            raise TaskError(f"{what}.object: {s.object!r} is not a valve (only valves turn)")
        for f in ("distance_m", "angle_deg", "at_least_deg"):
            v = getattr(s, f)
            if v is None:
                continue
            if f == "at_least_deg" and not np.isfinite(v):
                raise TaskError(f"{what}.{f} must be a finite angle (degrees); got {v}")
            if f != "at_least_deg" and not (np.isfinite(v) and v > 0):
                raise TaskError(f"{what}.{f} must be a positive finite number; got {v}")


def _check_events(task: TaskConfig) -> None:
    for i, e in enumerate(task.events):
        what = f"events[{i}]"
        if e.side not in EVENT_SIDES:
            raise TaskError(f"{what}.side must be 'local' or 'remote'; got {e.side!r}")
        kinds = {o.name: o.kind for o in getattr(task, e.side).objects}
        if e.object not in kinds:
            raise TaskError(f"{what}.object: no object {e.object!r} on the {e.side} side")
        if kinds[e.object] != "servoed":
            raise TaskError(
                f"{what}.object: {e.object!r} is {kinds[e.object]}; only a servoed object "
                "moves by events"
            )
        if not (np.isfinite(e.time_s) and e.time_s >= 0):
            raise TaskError(f"{what}.time_s must be a finite time >= 0; got {e.time_s}")
        if not (np.isfinite(e.duration_s) and e.duration_s > 0):
            raise TaskError(f"{what}.duration_s must be positive; got {e.duration_s}")
        check_pose(e.move, f"{what}.move")
    # One object follows one move at a time: a move starting before the last one ended
    # would leave its start pose undefined.
    last: dict[tuple, tuple] = {}
    for i, e in sorted(enumerate(task.events), key=lambda ie: ie[1].time_s):
        key = (e.side, e.object)
        if key in last and e.time_s < last[key][1]:
            raise TaskError(
                f"events[{i}].time_s: {e.side} {e.object!r} is still moving by "
                f"events[{last[key][0]}] until {last[key][1]:g} s; got {e.time_s:g} s"
            )
        last[key] = (i, e.time_s + e.duration_s)


def check_task(task: TaskConfig, base: Path | None = None) -> None:
    """Refuse a task no runner could run, with one line starting with the field's path.

    Args:
        task: the task.
        base: the folder that ``file`` models' relative paths start from (the task file's
            folder); ``None``: the current directory.

    Raises:
        TaskError: the first problem found.
    """
    if not task.name:
        raise TaskError("name: a task needs a name")
    for side in EVENT_SIDES:
        _check_side(getattr(task, side), side, base)
    _check_plan(task)
    _check_success(task)
    _check_events(task)
    if task.valve is not None:
        try:
            task.valve.params.validate()
        except ValueError as e:
            raise TaskError(f"valve.params: {e}") from None
        if task.valve.fit_points not in VALVE_FIT_POINTS:
            raise TaskError(
                f"valve.fit_points must be one of {list(VALVE_FIT_POINTS)}; got "
                f"{task.valve.fit_points!r}"
            )
