"""The task schema: a valid task file loads, and every bad field is refused with one line
naming the file and the field's path (a table of bad task files)."""

import copy

import pytest
import yaml

from drake_teleop.common.errors import InputError
from drake_teleop.tasks.schema import TaskError, load_task, load_task_text, task_names
from drake_teleop.tasks.schema.config import valve_grasp_frame


def _pose(xyz, rpy=(0.0, 0.0, 0.0)):
    return {"xyz": list(xyz), "rpy_deg": list(rpy)}


def _side():
    return {
        "base": _pose([0.0, 0.0, 0.0]),
        "objects": [
            {
                "name": "table",
                "model": {"kind": "box", "size": [0.6, 0.8, 0.05]},
                "pose": _pose([0.55, 0.0, 0.1]),
                "kind": "welded",
            },
            {
                "name": "cube",
                "model": {
                    "kind": "box",
                    "size": [0.04, 0.04, 0.04],
                    "mass_kg": 0.1,
                    "colour": [0.8, 0.2, 0.2, 1.0],
                },
                "pose": _pose([0.5, 0.1, 0.145]),
                "kind": "free",
            },
            {
                "name": "tray",
                "model": {"kind": "cylinder", "size": [0.1, 0.02]},
                "pose": _pose([0.0, -0.2, 0.035]),
                "parent": "table",
                "kind": "servoed",
            },
            {
                "name": "ball",
                "model": {"kind": "sphere", "size": [0.03], "mass_kg": 0.05},
                "pose": _pose([0.45, -0.1, 0.155]),
                "kind": "free",
            },
            {
                "name": "tap",
                "model": {"kind": "valve", "handle_deg": 180.0},
                "pose": _pose([0.2, 0.3, 0.025]),
                "parent": "table",
            },
        ],
        "frames": [
            {"name": "cube_grasp", "object": "cube", "pose": _pose([0, 0, 0], [180, 0, 0])},
            {"name": "tray_target", "object": "tray", "pose": _pose([0, 0, 0.03], [180, 0, 0])},
        ],
    }


def base_task() -> dict:
    """A task using every kind of object, step, predicate and an event (schema-valid)."""
    return {
        "name": "pick_demo",
        "local": _side(),
        "remote": _side(),
        "plan": [
            {"step": "reach", "frame": "cube_grasp", "offset": [0.0, 0.0, -0.1]},
            {"step": "reach", "frame": "cube_grasp"},
            {"step": "grasp", "object": "cube"},
            {"step": "lift", "height_m": 0.1},
            {"step": "carry", "frame": "tray_target", "offset": [0.0, 0.0, -0.05]},
            {"step": "place", "frame": "tray_target"},
            {"step": "release"},
            {"step": "via", "local": [0.4, 0.0, 0.4], "remote": [0.4, 0.05, 0.4]},
            {"step": "wait", "duration_s": 0.5},
            {"step": "reach", "frame": "tap.grasp"},
            {"step": "turn", "object": "tap", "degrees": 90.0},
        ],
        "success": [
            {
                "check": "at_frame",
                "object": "cube",
                "frame": "tray_target",
                "distance_m": 0.01,
                "angle_deg": 10.0,
            },
            {"check": "upright", "object": "cube", "angle_deg": 10.0},
            {"check": "turned", "object": "tap", "at_least_deg": 85.0},
            {"check": "not_dropped"},
        ],
        "events": [
            {
                "time_s": 5.0,
                "side": "remote",
                "object": "tray",
                "duration_s": 1.0,
                "move": _pose([0.05, 0.0, 0.0], [0.0, 0.0, 10.0]),
            }
        ],
        "valve": {"params": {"damping": 0.05}, "fit_points": "grasp"},
    }


def _write(tmp_path, data, name="task.yaml"):
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return p


def test_base_task_loads(tmp_path):
    task = load_task(_write(tmp_path, base_task()))
    assert task.name == "pick_demo"
    assert [o.kind for o in task.remote.objects] == ["welded", "free", "servoed", "free", "welded"]
    assert task.local.objects[2].model.size == [0.1, 0.02]
    assert [s.step for s in task.plan][:4] == ["reach", "reach", "grasp", "lift"]
    assert task.plan[0].offset == [0.0, 0.0, -0.1]
    assert task.events[0].move.rpy_deg == [0.0, 0.0, 10.0]
    assert task.success[0].distance_m == 0.01
    assert task.valve.params.damping == 0.05
    assert valve_grasp_frame("tap") == "tap.grasp"


def _set(path, value):
    """A mutation of the base task: the value at ``path`` (a list of keys and indices)."""

    def change(d):
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value

    return change


def _drop(path):
    def change(d):
        for k in path[:-1]:
            d = d[k]
        del d[path[-1]]

    return change


def _both(change_local):
    """The same mutation on both sides (for steps that must resolve on each side)."""

    def change(d):
        change_local(d)
        change_local({"local": d["remote"]})

    return change


def _overlapping_event(d):
    d["events"].append(dict(d["events"][0], time_s=5.5))


L = "local"
CASES = [
    # (id, mutation, fragment the one-line message must hold)
    ("no name", _set(["name"], ""), "name: a task needs a name"),
    (
        "unknown model kind",
        _set([L, "objects", 1, "model", "kind"], "cone"),
        "local.objects[1].model.kind: unknown model kind 'cone'",
    ),
    (
        "box size of 2",
        _set([L, "objects", 0, "model", "size"], [0.1, 0.2]),
        "local.objects[0].model.size must be 3 positive",
    ),
    (
        "cylinder size missing",
        _drop([L, "objects", 2, "model", "size"]),
        "local.objects[2].model.size: a cylinder model needs size",
    ),
    (
        "sphere negative radius",
        _set([L, "objects", 3, "model", "size"], [-0.03]),
        "local.objects[3].model.size must be 1 positive",
    ),
    (
        "negative mass",
        _set([L, "objects", 1, "model", "mass_kg"], -1.0),
        "local.objects[1].model.mass_kg must be positive",
    ),
    (
        "free without mass",
        _drop([L, "objects", 1, "model", "mass_kg"]),
        "local.objects[1].model.mass_kg: a free object needs a mass",
    ),
    (
        "colour out of range",
        _set([L, "objects", 1, "model", "colour"], [1.5, 0, 0, 1]),
        "local.objects[1].model.colour must be 4 numbers",
    ),
    (
        "colour of 3",
        _set([L, "objects", 1, "model", "colour"], [1.0, 0, 0]),
        "local.objects[1].model.colour must be 4 numbers",
    ),
    (
        "primitive with a path",
        _set([L, "objects", 3, "model", "path"], "ball.sdf"),
        "local.objects[3].model.path: a sphere model takes no path",
    ),
    (
        "valve with a size",
        _set([L, "objects", 4, "model", "size"], [0.1]),
        "local.objects[4].model.size: a valve model takes no size",
    ),
    (
        "free valve",
        _set([L, "objects", 4, "kind"], "free"),
        "local.objects[4].model: a valve is fixed",
    ),
    (
        "file without path",
        _set([L, "objects", 0, "model"], {"kind": "file"}),
        "local.objects[0].model.path: a file model needs a path",
    ),
    (
        "file of a wrong suffix",
        _set([L, "objects", 0, "model"], {"kind": "file", "path": "t.stl"}),
        "local.objects[0].model.path: a model file is one of",
    ),
    (
        "missing model file",
        _set([L, "objects", 0, "model"], {"kind": "file", "path": "no/t.sdf"}),
        "local.objects[0].model.path: no model file at",
    ),
    (
        "unknown package",
        _set([L, "objects", 0, "model"], {"kind": "file", "path": "package://nopkg/t.sdf"}),
        "local.objects[0].model.path: unknown package 'nopkg'",
    ),
    (
        "a web URL",
        _set([L, "objects", 0, "model"], {"kind": "file", "path": "https://x.org/t.sdf"}),
        "local.objects[0].model.path: a path relative to the task file or package://",
    ),
    (
        "unknown object kind",
        _set([L, "objects", 1, "kind"], "floating"),
        "local.objects[1].kind must be one of",
    ),
    (
        "unnamed object",
        _set([L, "objects", 1, "name"], ""),
        "local.objects[1].name: every object needs a name",
    ),
    (
        "object name twice",
        _set(["remote", "objects", 1, "name"], "table"),
        "remote.objects[1].name: 'table' is already the name of remote.objects[0]",
    ),
    (
        "unknown parent",
        _set([L, "objects", 2, "parent"], "shelf"),
        "local.objects[2].parent: no object 'shelf'",
    ),
    (
        "parent loop",
        _set([L, "objects", 0, "parent"], "tray"),
        "local.objects[0].parent: the parents of 'table' form a loop",
    ),
    (
        "pose of 2",
        _set([L, "objects", 0, "pose", "xyz"], [0.1, 0.2]),
        "local.objects[0].pose.xyz must be 3 finite numbers",
    ),
    (
        "pose far away",
        _set([L, "objects", 0, "pose", "xyz"], [1e5, 0, 0]),
        "local.objects[0].pose.xyz must lie within 100 m",
    ),
    (
        "base rpy of 4",
        _set(["remote", "base", "rpy_deg"], [0, 0, 0, 0]),
        "remote.base.rpy_deg must be 3 finite numbers",
    ),
    (
        "frame on no object",
        _set([L, "frames", 0, "object"], "mug"),
        "local.frames[0].object: no object 'mug'",
    ),
    (
        "frame name twice",
        _set([L, "frames", 1, "name"], "cube_grasp"),
        "local.frames[1].name: 'cube_grasp' is already the name of local.frames[0]",
    ),
    (
        "frame named like a valve's",
        _set([L, "frames", 1, "name"], "tap.grasp"),
        "local.frames[1].name: 'tap.grasp' is the grasp frame the valve 'tap' already carries",
    ),
    (
        "unnamed frame",
        _set([L, "frames", 0, "name"], ""),
        "local.frames[0].name: every frame needs a name",
    ),
    (
        "model_frame on a primitive",
        _set([L, "frames", 0, "model_frame"], "body"),
        "local.frames[0].model_frame: 'cube' is not a file model",
    ),
    ("unknown step", _set(["plan", 0, "step"], "push"), "plan[0].step must be one of"),
    ("reach without frame", _drop(["plan", 1, "frame"]), "plan[1].frame: a reach step needs frame"),
    (
        "frame on one side only",
        _set(["plan", 0, "frame"], "cube_grasp2"),
        "plan[0].frame: no frame 'cube_grasp2' on the local side",
    ),
    (
        "grasp with degrees",
        _set(["plan", 2, "degrees"], 10.0),
        "plan[2].degrees: a grasp step takes no degrees",
    ),
    ("grasp of no object", _set(["plan", 2, "object"], "mug"), "plan[2].object: no object 'mug'"),
    ("lift down", _set(["plan", 3, "height_m"], -0.1), "plan[3].height_m must be positive"),
    (
        "offset of 2",
        _set(["plan", 4, "offset"], [0.0, 0.1]),
        "plan[4].offset must be 3 finite numbers",
    ),
    (
        "release with a frame",
        _set(["plan", 6, "frame"], "cube_grasp"),
        "plan[6].frame: a release step takes no frame",
    ),
    ("via without remote", _drop(["plan", 7, "remote"]), "plan[7].remote: a via step needs remote"),
    ("via of 2", _set(["plan", 7, "local"], [0.4, 0.0]), "plan[7].local must be 3 finite numbers"),
    ("wait of 0 s", _set(["plan", 8, "duration_s"], 0.0), "plan[8].duration_s must be positive"),
    ("turn a box", _set(["plan", 10, "object"], "cube"), "plan[10].object: 'cube' is not a valve"),
    (
        "turn without degrees",
        _drop(["plan", 10, "degrees"]),
        "plan[10].degrees: a turn step needs degrees",
    ),
    ("unknown check", _set(["success", 0, "check"], "inside"), "success[0].check must be one of"),
    (
        "check on both sides",
        _set(["success", 0, "side"], "both"),
        "success[0].side must be 'local' or 'remote'",
    ),
    (
        "at_frame without distance",
        _drop(["success", 0, "distance_m"]),
        "success[0].distance_m: an at_frame check needs distance_m",
    ),
    (
        "at_frame to no frame",
        _set(["success", 0, "frame"], "shelf"),
        "success[0].frame: no frame 'shelf' on the remote side",
    ),
    (
        "negative angle",
        _set(["success", 1, "angle_deg"], -5.0),
        "success[1].angle_deg must be a positive finite number",
    ),
    (
        "turned a box",
        _set(["success", 2, "object"], "cube"),
        "success[2].object: 'cube' is not a valve",
    ),
    (
        "not_dropped with an object",
        _set(["success", 3, "object"], "cube"),
        "success[3].object: a not_dropped check takes no object",
    ),
    (
        "event on a free object",
        _set(["events", 0, "object"], "cube"),
        "events[0].object: 'cube' is free; only a servoed object moves",
    ),
    (
        "event on no object",
        _set(["events", 0, "object"], "mug"),
        "events[0].object: no object 'mug' on the remote side",
    ),
    (
        "event side",
        _set(["events", 0, "side"], "left"),
        "events[0].side must be 'local' or 'remote'",
    ),
    (
        "event before 0",
        _set(["events", 0, "time_s"], -1.0),
        "events[0].time_s must be a finite time >= 0",
    ),
    (
        "event of 0 s",
        _set(["events", 0, "duration_s"], 0.0),
        "events[0].duration_s must be positive",
    ),
    (
        "event move of 2",
        _set(["events", 0, "move", "xyz"], [0.0, 0.1]),
        "events[0].move.xyz must be 3 finite numbers",
    ),
    ("valve params", _set(["valve", "params", "damping"], -1.0), "valve.params:"),
    ("valve fit points", _set(["valve", "fit_points"], "all"), "valve.fit_points must be one of"),
    # Schema errors before the checks: unknown keys and wrong types, named by their path.
    (
        "unknown key",
        _set(["plan", 0, "frme"], "x"),
        "plan[0].frme: unknown field; nearest: plan[0].frame",
    ),
    ("unknown side key", _set([L, "obstacles"], []), "local.obstacles: unknown field"),
    (
        "size a number",
        _set([L, "objects", 0, "model", "size"], 0.3),
        "local.objects[0].model.size: must be a list",
    ),
    (
        "name a list",
        _set([L, "objects", 1, "name"], ["a"]),
        "local.objects[1].name: must be a string",
    ),
    ("plan a mapping", _set(["plan"], {"step": "reach"}), "plan: must be a list"),
    (
        "NaN mass",
        _set([L, "objects", 1, "model", "mass_kg"], float("nan")),
        "local.objects[1].model.mass_kg: must be a finite number",
    ),
    (
        "inf offset",
        _set(["plan", 0, "offset"], [0.0, 0.0, float("inf")]),
        "plan[0].offset[2]: must be a finite number",
    ),
    (
        "overlapping events",
        _overlapping_event,
        "events[1].time_s: remote 'tray' is still moving by events[0] until 6 s; got 5.5 s",
    ),
    (
        "at_frame with at_least_deg",
        _set(["success", 0, "at_least_deg"], 5.0),
        "success[0].at_least_deg: an at_frame check takes no at_least_deg",
    ),
]


@pytest.mark.parametrize(("change", "fragment"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_task_file(tmp_path, change, fragment):
    data = base_task()
    change(data)
    path = _write(tmp_path, data)
    with pytest.raises(TaskError) as e:
        load_task(path)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: "), msg
    assert fragment in msg, (fragment, msg)


def test_base_task_is_valid_before_each_change():
    """The table's rows fail only because of their change: the base is a valid task."""
    load_task_text(yaml.safe_dump(base_task()), "base")
    assert base_task() == copy.deepcopy(base_task())


TEXT_CASES = [
    (
        "duplicate key",
        "name: a\nname: b\n",
        "key 'name' appears twice in one mapping (lines 1 and 2)",
    ),
    (
        "nested duplicate",
        "name: a\nlocal:\n  base: {}\n  base: {}\n",
        "key 'local.base' appears twice",
    ),
    ("tab", "name: a\nlocal:\n\tbase: {}\n", "a tab character where YAML needs spaces"),
    ("empty", "", "it is empty"),
    ("not a mapping", "- 1\n- 2\n", "must be a mapping of TaskConfig's fields"),
]


@pytest.mark.parametrize(
    ("text", "fragment"), [c[1:] for c in TEXT_CASES], ids=[c[0] for c in TEXT_CASES]
)
def test_bad_task_text(tmp_path, text, fragment):
    path = _write(tmp_path, text)
    with pytest.raises(TaskError) as e:
        load_task(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg and fragment in msg, msg


def test_unknown_task_name_lists_the_shipped():
    with pytest.raises(TaskError, match="unknown task 'no_such_task'; shipped tasks: .*'valve'"):
        load_task("no_such_task")
    assert issubclass(TaskError, InputError)
    assert "valve" in task_names()


def test_missing_task_file(tmp_path):
    with pytest.raises(TaskError, match="no task file at"):
        load_task(tmp_path / "none.yaml")
