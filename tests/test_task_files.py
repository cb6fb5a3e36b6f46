"""The shipped task files: the valve scenes as tasks (the same scene, field for field), what
the valve runner refuses of a task (one line naming the field), and a user's own model
files (the manual's example, run from a folder outside the package)."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from drake_teleop.cli import main as cli
from drake_teleop.tasks.schema import TASK_DIR, TaskError, load_task, task_names
from drake_teleop.tasks.schema.model_files import inspect_model
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve.scene.config import SceneError
from drake_teleop.tasks.valve.scene.task_scene import scene_from_task, task_from_scene

ROOT = Path(__file__).resolve().parents[1]

#: Each shipped valve scene and the task file that describes it.
PAIRS = [
    ("default", "valve"),
    ("large", "valve_large"),
    ("viapoint", "valve_viapoint"),
    ("moving", "valve_moving"),
    ("moving_local", "valve_moving_local"),
]


def test_every_shipped_task_is_listed():
    assert set(task_names()) >= {task for _, task in PAIRS}
    assert all((TASK_DIR / f"{task}.yaml").is_file() for _, task in PAIRS)


@pytest.mark.parametrize(("scene_name", "task_name"), PAIRS)
def test_task_file_is_the_scene_field_for_field(scene_name, task_name):
    old = valve_scene.load_scene(scene_name)
    new = valve_scene.load_scene(task_name)
    assert new.name == task_name
    assert dataclasses.replace(new, name=old.name) == old
    # Every field, spelled out: the dataclass comparison above is not vacuous.
    assert dataclasses.asdict(dataclasses.replace(new, name=old.name)) == dataclasses.asdict(old)
    # The same file given by path, and the task the converter writes for the scene.
    assert valve_scene.load_scene(TASK_DIR / f"{task_name}.yaml") == new
    assert load_task(task_name) == task_from_scene(old, name=task_name)


@pytest.mark.parametrize("scene_name", [s for s, _ in PAIRS])
def test_scene_round_trips_through_a_task(scene_name):
    scene = valve_scene.load_scene(scene_name)
    assert scene_from_task(task_from_scene(scene)) == scene


def test_a_scene_with_other_valve_settings_round_trips():
    scene = valve_scene.load_scene("default")
    scene.valve.friction_torque = 0.5
    scene.fit_points = "axis_and_handle_ends"
    scene.turn_deg = 60.0
    scene.pregrasp_distance = 0.12
    task = task_from_scene(scene)
    assert task.valve is not None and task.valve.params.friction_torque == 0.5
    assert scene_from_task(task) == scene


def _valve_data() -> dict:
    return yaml.safe_load((TASK_DIR / "valve.yaml").read_text())


def _valve_moving_data() -> dict:
    return yaml.safe_load((TASK_DIR / "valve_moving.yaml").read_text())


def _swap_plan(d):
    d["plan"][1], d["plan"][2] = d["plan"][2], d["plan"][1]


def _add_object(d):
    d["local"]["objects"].append(
        {"name": "mug", "model": {"kind": "cylinder", "size": [0.04, 0.1], "mass_kg": 0.3},
         "pose": {"xyz": [0.4, 0.3, 0.05], "rpy_deg": [0, 0, 0]}, "kind": "free"}
    )  # fmt: skip


def _add_frame(d):
    d["local"]["frames"] = [{"name": "top", "object": "block"}]
    d["remote"]["frames"] = [{"name": "top", "object": "block"}]


def _set_at(path, value):
    def change(d):
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value

    return change


def _extra_local_valve(d):
    valve = dict(d["local"]["objects"][1], name="valve4")
    d["local"]["objects"].append(valve)


def _via_first(d):
    d["plan"].insert(0, {"step": "via", "local": [0.4, 0, 0.5], "remote": [0.4, 0, 0.5]})


RUNNER_CASES = [
    (
        "another object",
        _valve_data,
        _add_object,
        "local.objects[5]: the valve runner runs a block (a box) with valves on it; 'mug'",
    ),
    (
        "frames of its own",
        _valve_data,
        _add_frame,
        "local.frames[0]: the valve runner fits the mapping on the valves' grasp frames",
    ),
    (
        "grasp before reaching",
        _valve_data,
        _swap_plan,
        "plan[1]: the valve runner runs, per valve, reach (pre-grasp), reach, grasp",
    ),
    (
        "two turn angles",
        _valve_data,
        _set_at(["plan", 9, "degrees"], 45.0),
        "plan[9].degrees: the valve runner turns every valve by one angle (90.0)",
    ),
    (
        "a sideways pre-grasp",
        _valve_data,
        _set_at(["plan", 0, "offset"], [0.05, 0.0, -0.1]),
        "plan[0].offset: the valve runner starts each valve at a pre-grasp",
    ),
    (
        "a retreat of another length",
        _valve_data,
        _set_at(["plan", 5, "offset"], [0.0, 0.0, -0.2]),
        "plan[5]: the valve runner runs, per valve",
    ),
    (
        "a wait",
        _valve_data,
        _set_at(["plan", 4], {"step": "wait", "duration_s": 1.0}),
        "plan[4].step: the valve runner has no wait step",
    ),
    (
        "a via before the first valve",
        _valve_data,
        _via_first,
        "plan[0]: the valve runner passes via-points after a valve's retreat",
    ),
    (
        "an unturned valve",
        _valve_data,
        lambda d: d.__setitem__("plan", d["plan"][:18]),
        "plan: the valve runner turns every valve; the plan leaves ['valve3'] unturned",
    ),
    (
        "a steps short",
        _valve_data,
        lambda d: d["plan"].pop(),
        "plan: the valve runner expects 24 steps for 4 valves; got 23",
    ),
    (
        "another success angle",
        _valve_data,
        _set_at(["success", 0, "at_least_deg"], 60.0),
        "success[0]: the valve runner counts a trial a success when every remote valve",
    ),
    (
        "a missing success check",
        _valve_data,
        lambda d: d["success"].pop(),
        "success: the valve runner counts every remote valve; a turned check is missing",
    ),
    (
        "a valve on one side",
        _valve_data,
        _extra_local_valve,
        "local.objects: the valves ['valve4'] have no namesake on the remote side",
    ),
    (
        "a valve off the block",
        _valve_data,
        _set_at(["local", "objects", 1, "parent"], ""),
        "local.objects[1].parent: the valve runner mounts every valve on the block 'block'",
    ),
    (
        "a free block",
        _valve_data,
        _set_at(["local", "objects", 0, "kind"], "free"),
        "local.objects[0].model.mass_kg: a free object needs a mass",
    ),
    (
        "a coloured block",
        _valve_data,
        _set_at(["local", "objects", 0, "model", "colour"], [1, 0, 0, 1]),
        "local.objects[0].model.colour: the valve runner takes no colour for the block",
    ),
    (
        "a lifting event",
        _valve_moving_data,
        _set_at(["events", 0, "move", "xyz"], [0.0, 0.0, 0.05]),
        "events[0].move: the valve runner moves a block in its horizontal plane only",
    ),
    (
        "a grasp out of reach",
        _valve_data,
        _set_at(["remote", "objects", 0, "pose", "xyz"], [1.5, 0.0, 0.17]),
        "remote valve 0: grasp point",
    ),
]


@pytest.mark.parametrize(
    ("data", "change", "fragment"), [c[1:] for c in RUNNER_CASES], ids=[c[0] for c in RUNNER_CASES]
)
def test_valve_runner_refuses(tmp_path, data, change, fragment):
    d = data()
    change(d)
    path = tmp_path / "task.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    with pytest.raises(SceneError) as e:
        valve_scene.load_scene(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{path}: "), msg
    assert fragment in msg, (fragment, msg)


def test_unknown_name_lists_scenes_and_tasks():
    with pytest.raises(
        SceneError, match=r"unknown valve scene 'nope'; shipped scenes: .*shipped tasks: .*'valve'"
    ):
        valve_scene.load_scene("nope")


def test_the_valve_command_refuses_a_bad_task_in_one_line(tmp_path, capsys):
    d = _valve_data()
    _swap_plan(d)
    path = tmp_path / "task.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    out = tmp_path / "run"
    capsys.readouterr()
    rc = cli.main(["valve", "--scene", str(path), "--out", str(out), "--no-plots"])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "plan[1]:" in err and "Traceback" not in err, err
    assert not out.exists()


# The manual's example of a user's own model: docs/tasks.md's code blocks, written into a
# folder outside the package and loaded from there.
_BLOCK = re.compile(r"^```(\w+) title=\"([^\"]+)\"\n(.*?)^```", re.S | re.M)


def _manual_example(folder: Path) -> Path:
    text = (ROOT / "docs" / "tasks.md").read_text()
    files = {name: body for _, name, body in _BLOCK.findall(text)}
    assert {"my_task/pick_part.yaml", "my_task/models/part.sdf", "my_task/models/part.obj"} <= set(
        files
    ), sorted(files)
    for name, body in files.items():
        p = folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(body)
    return folder / "my_task" / "pick_part.yaml"


def test_the_manuals_own_model_example_loads(tmp_path, monkeypatch):
    path = _manual_example(tmp_path)
    monkeypatch.chdir(tmp_path)  # relative paths start from the task file, not from here
    task = load_task(path)
    part = next(o for o in task.remote.objects if o.name == "part")
    assert part.model.kind == "file" and part.kind == "free"
    info = inspect_model(part.model.path, "remote.objects[1].model", path.parent, free=True)
    assert info.bodies == ["part"] and info.collision_geometries >= 1
    assert info.masses_kg["part"] == pytest.approx(0.12)
    assert "grip" in info.frames
    # The valve runner cannot run it, and says so in one line.
    with pytest.raises(SceneError, match=r"objects\[\d\]: the valve runner runs a block"):
        valve_scene.load_scene(path)


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new))


def test_a_missing_model_file(tmp_path):
    path = _manual_example(tmp_path)
    (path.parent / "models" / "part.sdf").unlink()
    with pytest.raises(
        TaskError, match=r"local\.objects\[1\]\.model\.path: no model file at .*part\.sdf"
    ):
        load_task(path)


def test_a_missing_mesh(tmp_path):
    path = _manual_example(tmp_path)
    (path.parent / "models" / "part.obj").unlink()
    with pytest.raises(TaskError) as e:
        load_task(path)
    msg = str(e.value)
    assert "\n" not in msg and "local.objects[1].model.path: Drake cannot load" in msg, msg
    assert "part.obj" in msg


def test_a_model_without_inertia(tmp_path):
    path = _manual_example(tmp_path)
    sdf = path.parent / "models" / "part.sdf"
    text = sdf.read_text()
    sdf.write_text(re.sub(r"<inertial>.*?</inertial>", "", text, flags=re.S))
    with pytest.raises(TaskError) as e:
        load_task(path)
    msg = str(e.value)
    assert "local.objects[1].model.path:" in msg and "link 'part' has no <inertial>" in msg, msg


def test_a_frame_the_model_lacks(tmp_path):
    path = _manual_example(tmp_path)
    _edit(path, "model_frame: grip", "model_frame: handle")
    with pytest.raises(TaskError) as e:
        load_task(path)
    msg = str(e.value)
    assert "local.frames[0].model_frame: no frame 'handle' in" in msg, msg
    assert "'grip'" in msg  # the frames it has


def test_a_model_without_collision_geometry(tmp_path):
    path = _manual_example(tmp_path)
    sdf = path.parent / "models" / "part.sdf"
    sdf.write_text(re.sub(r"<collision.*?</collision>", "", sdf.read_text(), flags=re.S))
    with pytest.raises(TaskError, match=r"model\.path: .* has no collision geometry"):
        load_task(path)


def test_a_welded_fixture_needs_no_inertia(tmp_path):
    path = _manual_example(tmp_path)
    sdf = path.parent / "models" / "part.sdf"
    sdf.write_text(re.sub(r"<inertial>.*?</inertial>", "", sdf.read_text(), flags=re.S))
    path.write_text(path.read_text().replace("kind: free", "kind: welded"))
    task = load_task(path)
    assert all(o.kind == "welded" for side in (task.local, task.remote) for o in side.objects)


def test_a_package_url_model():
    from drake_teleop.world.valve_model import VALVE_SDF_URL

    info = inspect_model(VALVE_SDF_URL, "x.model", None, free=False)
    assert info.path.is_file() and info.bodies


def test_a_scene_written_as_a_task_file_loads_back(tmp_path):
    """The manual's recipe: ``yaml_dump_typed(task_from_scene(...))`` is a task file."""
    from pydrake.common.yaml import yaml_dump_typed

    scene = valve_scene.load_scene("viapoint")
    path = tmp_path / "mine.yaml"
    path.write_text(yaml_dump_typed(task_from_scene(scene, name="mine")))
    assert load_task(path).name == "mine"
    assert valve_scene.load_scene(path) == dataclasses.replace(scene, name="mine")


@pytest.mark.parametrize(("scene_name", "task_name"), PAIRS)
def test_fit_data_of_a_valve_task_is_the_scenes_to_the_bit(scene_name, task_name):
    """The general frame geometry (objects, parents, the valves' grasp frames, via steps)
    gives the valve runner's own fit data, bit for bit."""
    from drake_teleop.tasks.schema.geometry import fit_frames, fit_poses
    from drake_teleop.tasks.valve.scene.geometry import fit_poses as scene_fit_poses

    task = load_task(task_name)
    assert fit_frames(task) == [f"valve{i}.grasp" for i in range(4)]
    for a, b in zip(
        scene_fit_poses(valve_scene.load_scene(scene_name)), fit_poses(task), strict=True
    ):
        assert np.array_equal(a.positions, b.positions)
        assert np.array_equal(a.quaternions, b.quaternions)
        assert np.array_equal(a.orientation_weights, b.orientation_weights)


def test_frames_of_the_manuals_example(tmp_path):
    from drake_teleop.tasks.schema.geometry import fit_frames, fit_poses, frame_transforms

    path = _manual_example(tmp_path)
    task = load_task(path)
    assert fit_frames(task) == ["part_grasp", "tray_drop", "part_on_tray"]
    local, remote = fit_poses(task, base=path.parent)
    # The grasp frame is the SDF's <frame name="grip">, 1.5 cm above the part's centre.
    np.testing.assert_allclose(local.positions[0], [0.5, 0.15, 0.155], atol=1e-12)
    np.testing.assert_allclose(remote.positions[0], [0.48, 0.2, 0.175], atol=1e-12)
    # The remote tray: on the table turned 15 degrees, itself at [0.05, -0.2] on it.
    X = frame_transforms(task, "remote", path.parent)["tray_drop"]
    c, s = np.cos(np.radians(15)), np.sin(np.radians(15))
    p_table = np.array([0.55, 0.05, 0.10])
    want = p_table + np.array([c * 0.05 + s * 0.2, s * 0.05 - c * 0.2, 0.03 + 0.065])
    np.testing.assert_allclose(X.translation(), want, atol=1e-12)
    # The grasp frame points down (rpy 180 about x): its z is the world's -z.
    np.testing.assert_allclose(X.rotation().matrix()[:, 2], [0, 0, -1], atol=1e-12)


def test_success_predicates_on_given_poses(tmp_path):
    from pydrake.math import RigidTransform, RollPitchYaw

    from drake_teleop.tasks.schema.geometry import frame_transforms
    from drake_teleop.tasks.schema.success import evaluate_success

    path = _manual_example(tmp_path)
    task = load_task(path)
    verdict = {r["check"]: r for r in evaluate_success(task, {}, base=path.parent)}
    assert not verdict["at_frame"]["ok"] and verdict["at_frame"]["distance_m"] > 0.1
    assert verdict["upright"]["ok"] and verdict["not_dropped"]["ok"]
    target = frame_transforms(task, "remote", path.parent)["part_on_tray"]
    placed = {"remote": {"part": target}}
    assert all(r["ok"] for r in evaluate_success(task, placed, base=path.parent))
    off = RigidTransform(target.rotation(), target.translation() + [0.02, 0.0, 0.0])
    r = evaluate_success(task, {"remote": {"part": off}}, base=path.parent)[0]
    assert not r["ok"] and r["distance_m"] == pytest.approx(0.02)
    tilted = target.multiply(RigidTransform(RollPitchYaw(np.radians([20.0, 0, 0])), [0, 0, 0]))
    by = {
        r["check"]: r
        for r in evaluate_success(task, {"remote": {"part": tilted}}, base=path.parent)
    }
    assert not by["upright"]["ok"] and by["upright"]["angle_deg"] == pytest.approx(20.0)
    assert not by["at_frame"]["ok"] and by["at_frame"]["angle_deg"] == pytest.approx(20.0)
    fallen = RigidTransform(target.rotation(), [0.6, 0.6, 0.0])
    by = {
        r["check"]: r
        for r in evaluate_success(task, {"remote": {"part": fallen}}, base=path.parent)
    }
    assert not by["not_dropped"]["ok"] and by["not_dropped"]["drop_m"] == pytest.approx(0.16)
    # A valve task: turned at least 85 degrees, each valve.
    valve = load_task("valve")
    turned = {"remote": {f"valve{i}": 90.0 for i in range(4)}}
    assert all(r["ok"] for r in evaluate_success(valve, {}, turned))
    turned["remote"]["valve2"] = 80.0
    assert [r["ok"] for r in evaluate_success(valve, {}, turned)] == [True, True, False, True]


def _rest(task, side, base, seconds=0.5):
    """Each placed object's ``X_WO`` at the start and after ``seconds`` of simulation (no
    robot: the objects alone, 1 ms SAP steps as the bilateral diagram's plants)."""
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from drake_teleop.tasks.schema.plant import TaskObjectsExtension

    builder = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap")
    plant, _ = AddMultibodyPlant(config, builder)
    ext = TaskObjectsExtension(task, base)
    ext.add_to_plant(side, plant, None)
    plant.Finalize()
    simulator = Simulator(builder.Build())
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    frames = ext.added[side].frames
    X0 = {n: f.CalcPoseInWorld(context) for n, f in frames.items()}
    simulator.AdvanceTo(seconds)
    return ext.added[side], X0, {n: f.CalcPoseInWorld(context) for n, f in frames.items()}


@pytest.mark.parametrize("side", ["local", "remote"])
def test_the_manuals_part_rests_on_its_table(tmp_path, side):
    from drake_teleop.tasks.schema.geometry import object_transforms
    from drake_teleop.tasks.schema.success import evaluate_success

    path = _manual_example(tmp_path)
    task = load_task(path)
    added, X0, X1 = _rest(task, side, path.parent)
    assert set(added.bodies) == {"part"}  # the table and the tray are welded geometry
    # Placed where the task says, its collision geometry from the OBJ holding it up.
    start = object_transforms(task, side)["part"]
    np.testing.assert_allclose(X0["part"].translation(), start.translation(), atol=1e-12)
    assert np.linalg.norm(X1["part"].translation() - start.translation()) < 1e-3
    task.success = [s for s in task.success if s.check != "at_frame"]
    for s in task.success:
        s.side = side
    assert all(r["ok"] for r in evaluate_success(task, {side: X1}, base=path.parent))


def test_free_primitives_rest_and_welded_ones_ride_on_them():
    from drake_teleop.tasks.schema import load_task_text

    text = """
name: primitives
local:
  objects:
    - {name: table, model: {kind: box, size: [0.6, 0.8, 0.04]}, pose: {xyz: [0.5, 0.0, 0.1]}}
    - name: cube
      model: {kind: box, size: [0.04, 0.04, 0.04], mass_kg: 0.1}
      pose: {xyz: [0.45, 0.1, 0.14]}
      kind: free
    - name: can
      model: {kind: cylinder, size: [0.03, 0.1], mass_kg: 0.2, colour: [0.8, 0.1, 0.1, 1.0]}
      pose: {xyz: [0.55, -0.1, 0.17]}
      kind: free
    - name: ball
      model: {kind: sphere, size: [0.025], mass_kg: 0.05}
      pose: {xyz: [0.6, 0.2, 0.145]}
      kind: free
    - name: lid
      model: {kind: cylinder, size: [0.02, 0.01]}
      parent: can
      pose: {xyz: [0.0, 0.0, 0.055]}
remote: {}
"""
    task = load_task_text(text, "primitives.yaml")
    added, X0, X1 = _rest(task, "local", None)
    assert set(added.bodies) == {"cube", "can", "ball"}
    for name in ("cube", "can", "ball"):
        # Resting: sunk by at most the point contact's few millimetres, still upright.
        assert np.linalg.norm(X1[name].translation() - X0[name].translation()) < 3e-3, name
        assert X1[name].rotation().matrix()[2, 2] > np.cos(np.radians(1.0)), name
    # The lid is welded geometry on the can's body (it rides on the can).
    from pydrake.geometry import SceneGraph
    from pydrake.multibody.plant import MultibodyPlant

    from drake_teleop.tasks.schema.plant import add_task_objects

    plant, scene_graph = MultibodyPlant(0.0), SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    objs = add_task_objects(plant, task, "local")
    assert len(plant.GetCollisionGeometriesForBody(objs.bodies["can"])) == 2


def test_servoed_objects_are_not_placed_yet():
    from pydrake.multibody.plant import MultibodyPlant

    from drake_teleop.tasks.schema.plant import add_task_objects

    task = load_task("valve_moving")
    with pytest.raises(
        TaskError, match=r"remote\.objects\[0\]\.kind: servoed objects are not placed"
    ):
        add_task_objects(MultibodyPlant(0.001), task, "remote")


def _goal_tuple(g):
    return (
        g.X_WE.GetAsMatrix4().tobytes(),
        g.gripper_closed,
        g.duration_s,
        g.position_tolerance_m,
        g.angle_tolerance_rad,
        g.timeout_s,
        g.hold_s,
        g.valve,
        g.label,
    )


@pytest.mark.parametrize("method", ["iterative", "direct"])
@pytest.mark.parametrize(("scene_name", "task_name"), [p for p in PAIRS if "moving" not in p[0]])
def test_plan_goals_of_a_valve_task_are_the_valve_script_to_the_bit(scene_name, task_name, method):
    """The general plan semantics reproduce the valve runner's own operator script (its
    targets, gripper, timings, tolerances and labels), for the learned methods and for
    the direct baseline aiming at the remote frames."""
    from pydrake.math import RigidTransform

    from drake_teleop.tasks.operator_plan import plan_goals
    from drake_teleop.tasks.valve import script

    scene = valve_scene.load_scene(scene_name)
    home = RigidTransform([0.3, 0.0, 0.5])
    want = script.task_script(
        script.operator_targets(method, scene),
        scene,
        speed_scale=1.1,
        home_X_WE=home,
        via_points=script.operator_via_points(method, scene),
    )
    got = plan_goals(load_task(task_name), method=method, speed_scale=1.1, home_X_WE=home)
    assert [_goal_tuple(g) for g in got] == [_goal_tuple(g) for g in want]


def test_plan_goals_of_the_manuals_pick_and_place(tmp_path):
    from drake_teleop.tasks.operator_plan import plan_goals
    from drake_teleop.tasks.schema.geometry import frame_transforms

    path = _manual_example(tmp_path)
    task = load_task(path)
    goals = plan_goals(task, base=path.parent)
    assert [g.label for g in goals] == [
        "pregrasp", "approach", "close", "lift", "carry", "place", "open", "retreat",
    ]  # fmt: skip
    assert [g.gripper_closed for g in goals] == [False, False, True, True, True, True, False, False]
    X = frame_transforms(task, "local", path.parent)
    p = {g.label: g.X_WE.translation() for g in goals}
    grasp, drop = X["part_grasp"].translation(), X["tray_drop"].translation()
    # The grasp frame points down: backing off along its z is going up.
    np.testing.assert_allclose(p["pregrasp"], grasp + [0, 0, 0.10], atol=1e-12)
    np.testing.assert_allclose(p["lift"], grasp + [0, 0, 0.10], atol=1e-12)
    np.testing.assert_allclose(p["carry"], drop + [0, 0, 0.05], atol=1e-12)
    np.testing.assert_allclose(p["place"], drop + [0, 0, 0.01], atol=1e-12)  # let go 1 cm up
    np.testing.assert_allclose(p["retreat"], drop + [0, 0, 0.10], atol=1e-12)
    # The direct baseline aims at the remote tray.
    remote = frame_transforms(task, "remote", path.parent)["tray_drop"].translation()
    direct = {
        g.label: g.X_WE.translation() for g in plan_goals(task, method="direct", base=path.parent)
    }
    np.testing.assert_allclose(direct["place"], remote + [0, 0, 0.01], atol=1e-12)


def test_a_plan_that_does_not_start_with_a_reach_needs_a_home():
    from drake_teleop.tasks.operator_plan import plan_goals

    task = load_task("valve")
    task.plan = task.plan[2:]
    with pytest.raises(TaskError, match=r"plan\[0\]: a grasp step acts where the hand is"):
        plan_goals(task)


@pytest.mark.slow
def test_a_pick_and_place_trial_of_the_manuals_example(tmp_path):
    """The ideal operator picks the user's own part and the remote robot, through the
    fitted mapping, puts its part on its tray (placed and turned elsewhere) within 1 cm
    (about 30 s on the development machine)."""
    from drake_teleop.tasks.pick.trial import run_task_trial

    path = _manual_example(tmp_path)
    r = run_task_trial(load_task(path), "iterative", base=path.parent)
    assert r["operator_done"]
    assert r["success"], r["checks"]
    assert r["placement_error_m"] < 0.01 and r["placement_error_deg"] < 10.0
    # The local part went onto the local tray too (the operator's own hand moved it).
    local = {c["check"]: c for c in r["local_checks"]}
    assert local["at_frame"]["distance_m"] < 0.02 and local["upright"]["ok"]


def test_a_task_trial_refuses_events_and_bad_input(tmp_path, capsys):
    from drake_teleop.tasks.pick import trial, trials

    with pytest.raises(TaskError, match="events: a task trial does not move servoed objects"):
        trial.run_task_trial(load_task("valve_moving"), "iterative")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nplan: [{step: fly}]\n")
    capsys.readouterr()
    assert trials.main([str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "plan[0].step must be one of" in err, err


def test_the_shipped_pick_place_task():
    """Three objects of different shapes, placed and turned differently on the remote
    side; the valve runner refuses it in one line."""
    from drake_teleop.tasks.operator_plan import plan_goals
    from drake_teleop.tasks.schema.geometry import fit_frames, object_transforms

    task = load_task("pick_place")
    free = {o.name: o.model.kind for o in task.remote.objects if o.kind == "free"}
    assert free == {"block": "box", "can": "cylinder", "slab": "box"}
    assert len({tuple(o.model.size) for o in task.remote.objects if o.kind == "free"}) == 3
    local, remote = object_transforms(task, "local"), object_transforms(task, "remote")
    for name in ("block", "slab", "tray"):
        d = local[name].inverse().multiply(remote[name])
        assert np.linalg.norm(d.translation()) > 0.03, name  # placed elsewhere
    assert len(fit_frames(task)) == 9
    labels = [g.label for g in plan_goals(task)]
    assert labels.count("close") == 3 and labels.count("place") == 3
    with pytest.raises(SceneError, match=r"pick_place.yaml: local.objects\[1\]: the valve runner"):
        valve_scene.load_scene("pick_place")


def test_the_shipped_peg_in_hole_task():
    """A 2 cm peg and a hole 3 mm wider on each side, the remote fixture placed and turned
    otherwise; the frames the mapping is fitted on include where the insertion starts."""
    from drake_teleop.tasks.schema.geometry import fit_frames, frame_transforms

    task = load_task("peg_in_hole")
    assert fit_frames(task) == ["peg_grasp", "peg_in_hole", "peg_drop", "peg_above"]
    for side in ("local", "remote"):
        objects = {o.name: o for o in getattr(task, side).objects}
        left, right = objects["wall_left"], objects["wall_right"]
        gap = (left.pose.xyz[1] - left.model.size[1] / 2) - (
            right.pose.xyz[1] + right.model.size[1] / 2
        )
        assert gap - objects["peg"].model.size[0] == pytest.approx(0.006)  # 3 mm a side
        X = frame_transforms(task, side)
        # The insertion starts straight above where the peg ends.
        d = X["peg_drop"].inverse().multiply(X["peg_above"]).translation()
        np.testing.assert_allclose(d, [0.0, 0.0, -0.05], atol=1e-12)
    X_l, X_r = (frame_transforms(task, s)["peg_in_hole"] for s in ("local", "remote"))
    assert np.linalg.norm(X_l.translation() - X_r.translation()) > 0.05


@pytest.mark.slow
def test_an_nn_task_mapping_is_trained_once_per_layout(tmp_path, monkeypatch):
    # The cache is keyed by the fitted frames: the same layout reads the entry (training
    # again would fail here), a moved object trains and stores a second one.
    from drake_teleop.mappings import FlowMapping
    from drake_teleop.tasks.pick.trial import fit_task_mapping
    from drake_teleop.tasks.pick.trials import perturb_task, sample_task_trials
    from drake_teleop.tasks.valve import fits

    path = TASK_DIR / "peg_in_hole.yaml"
    task = load_task(path)
    first = fit_task_mapping(task, "nn", path.parent, cache_dir=tmp_path)
    assert first.fit_report.converged
    assert len(list(tmp_path.glob("flow_*.npz"))) == 1

    def no_training(*args, **kwargs):
        raise AssertionError("trained again")

    with monkeypatch.context() as m:
        m.setattr(fits.FlowMapping, "fit", no_training)
        again = fit_task_mapping(task, "nn", path.parent, cache_dir=tmp_path)
    p, q = np.array([[0.5, 0.1, 0.2]]), np.array([[0.0, 1.0, 0.0, 0.0]])
    for a, b in zip(again.forward(p, q), first.forward(p, q), strict=True):
        np.testing.assert_array_equal(a, b)
    moved = perturb_task(task, sample_task_trials(2, 0)[1])
    assert isinstance(fit_task_mapping(moved, "nn", path.parent, cache_dir=tmp_path), FlowMapping)
    assert len(list(tmp_path.glob("flow_*.npz"))) == 2
    # No cache: nothing read or written.
    with monkeypatch.context() as m:
        m.setattr(fits.FlowMapping, "fit", no_training)
        with pytest.raises(AssertionError, match="trained again"):
            fit_task_mapping(task, "nn", path.parent, cache_dir=False)
