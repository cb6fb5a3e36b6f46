"""Simulations of the full bilateral diagram (two Pandas coupled through a mapping)."""

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.mappings import (
    DirectMapping,
    FlowMapping,
    IterativeMapping,
    Poses,
)
from drake_teleop.mappings import quaternion as quat
from drake_teleop.operators.scripted_config import Waypoint
from drake_teleop.robots.panda import PANDA_TAU_MAX
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.demo import demo_script
from drake_teleop.teleop.handles import logs_to_dict
from drake_teleop.world.world import ee_pose
from drake_teleop.world.world_config import (
    BoxConfig,
    SideConfig,
    ValveConfig,
)

IDENTITY = DirectMapping.identity(3)


def _simulate(config, mapping, script, t_end):
    handles = MakeBilateralTeleopDiagram(config, mapping, script=script)
    sim = handles.create_simulator()
    sim.AdvanceTo(t_end)
    return handles, logs_to_dict(handles, sim.get_context())


def _push_down_script(config, depth=0.10):
    X0 = ee_pose(config.local)
    X1 = RigidTransform(X0.rotation(), X0.translation() - [0.0, 0.0, depth])
    return [Waypoint(X1, duration_s=1.5, position_tolerance=0.005, timeout_s=1.5)]


@pytest.mark.slow
def test_without_operator_both_robots_stay_still():
    handles, logs = _simulate(BilateralTeleopConfig(), IDENTITY, None, 1.0)
    for side in ("local", "remote"):
        p = logs[f"{side}_ee_pose"][:, :3]
        assert np.abs(p - p[0]).max() < 1e-3, side
        assert np.abs(logs[f"{side}_ee_velocity"]).max() < 5e-3, side
    assert handles.operator is None and "operator_wrench" not in logs


@pytest.fixture(scope="module")
def free_push():
    config = BilateralTeleopConfig()
    return _simulate(config, IDENTITY, _push_down_script(config), 3.0)


@pytest.mark.slow
def test_remote_follows_the_pushed_local_robot(free_push):
    handles, logs = free_push
    local = logs["local_ee_pose"][:, :3]
    remote = logs["remote_ee_pose"][:, :3]
    # The operator moved the local robot 10 cm down...
    assert local[0, 2] - local[-1, 2] > 0.09
    # ...and the remote robot followed: within 1 cm while moving (4.4 mm measured), 1 mm
    # once settled (0.3 mm measured).
    err = np.linalg.norm(local - remote, axis=1)
    assert err.max() < 0.01
    assert err[-20:].max() < 1e-3
    # Torques stayed within the Panda's limits on both robots.
    for side in ("local", "remote"):
        assert (np.abs(logs[f"{side}_joint_torque"]) <= PANDA_TAU_MAX + 1e-9).all()
    assert logs["operator_waypoint"][-1, 0] == 1  # the push was completed


@pytest.mark.slow
def test_blocked_remote_robot_is_felt_by_the_operator(free_push):
    config = BilateralTeleopConfig()
    X0 = ee_pose(config.remote)
    # A box whose top is 4 cm below the remote tool centre point stops the fingers.
    top = X0.translation()[2] - 0.04
    config.remote.obstacles = [
        BoxConfig(
            size=[0.3, 0.3, 0.1],
            name="blocker",
            pose=PoseConfig(xyz=[*X0.translation()[:2], top - 0.05]),
        )
    ]
    _, blocked = _simulate(config, IDENTITY, _push_down_script(config), 3.0)
    _, free = free_push
    remote_z = blocked["remote_ee_pose"][:, 2]
    assert remote_z.min() > top - 0.01  # the remote robot did not go through the box
    f_free = np.linalg.norm(free["operator_wrench"][-50:, 3:], axis=1).mean()
    f_blocked = np.linalg.norm(blocked["operator_wrench"][-50:, 3:], axis=1).mean()
    # Haptic feedback: holding the local robot where the remote one cannot go takes force
    # (measured 3.3 N against 0.14 N unobstructed).
    assert f_blocked > 1.5
    assert f_blocked > 5 * f_free
    # The local robot is held back too (by the local impedance, 0.1 x 600 N/m, against the
    # operator's 300 N/m arm): it stops short of where it went unobstructed.
    assert blocked["local_ee_pose"][-1, 2] > free["local_ee_pose"][-1, 2] + 0.005


@pytest.mark.slow
def test_references_change_only_at_hold_instants(free_push):
    _, logs = free_push
    for name in ("remote_reference_pose", "local_reference_pose", "remote_reference_velocity"):
        t, x = logs[f"{name}_t"], logs[name]
        assert np.allclose(np.diff(t), 1e-3)  # logged every step
        changed = np.flatnonzero(np.any(np.diff(x, axis=0) != 0.0, axis=1)) + 1
        assert len(changed) > 50, name  # the reference did move
        # The hold updates at k * 10 ms; a logger publishes at the end of a step, so the new
        # value first shows in the sample 1 ms later. Every change has that same phase.
        phase = (t[changed] - 1e-3) / 0.01
        assert np.abs(phase - np.round(phase)).max() < 1e-6, name


def _fit_data():
    rng = np.random.default_rng(0)
    x = np.array([[0.45, -0.1, 0.3], [0.5, 0.1, 0.35], [0.35, 0.0, 0.45], [0.55, 0.05, 0.25]])
    qa = np.tile(quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi), (4, 1))
    x2 = x + rng.normal(scale=0.03, size=x.shape)
    qb = quat.multiply(quat.from_axis_angle(rng.normal(size=(4, 3)), np.full(4, 0.2)), qa)
    return Poses(x, qa), Poses(x2, qb)


MAPPING_KINDS = {
    "direct": lambda: DirectMapping(
        quat.from_axis_angle(np.array([0, 0, 1.0]), 0.1), np.array([0.02, 0.0, 0.0])
    ),
    "iterative": lambda: IterativeMapping.fit(*_fit_data()),
    "flow": lambda: FlowMapping.fit(*_fit_data(), max_steps=300, max_seconds=60, progress=False),
}


@pytest.mark.parametrize(
    "kind,make",
    # The flow's training takes seconds: the fast tier builds the diagram with the others.
    [
        pytest.param(k, f, marks=[pytest.mark.slow] if k == "flow" else [])
        for k, f in MAPPING_KINDS.items()
    ],
    ids=list(MAPPING_KINDS),
)
def test_diagram_builds_and_runs_for_each_mapping_kind(kind, make):
    mapping = make()
    assert mapping.kind == kind
    handles = MakeBilateralTeleopDiagram(
        BilateralTeleopConfig(), mapping, script=demo_script(BilateralTeleopConfig())
    )
    for name in (
        "forward_mapping",
        "backward_mapping",
        "operator",
        "local_plant",
        "remote_impedance_controller",
        "remote_reference_pose_hold",
    ):
        handles.diagram.GetSubsystemByName(name)  # raises if there is none of that name
    sim = handles.create_simulator()
    sim.AdvanceTo(0.1)
    # 0.1 s at 100 Hz: the mapping ran about 10 times (plus the initialisation).
    fwd = handles.forward_mapping
    stats = fwd.eval_stats(fwd.GetMyContextFromRoot(sim.get_context()))
    assert 10 <= stats.eval_count <= 12
    assert stats.mean_eval_time_ms > 0
    logs = logs_to_dict(handles, sim.get_context())
    # The hold carries the mapped local pose (sampled at most 10 ms earlier). (The logged
    # remote reference is what the controller tracks: with this mapping's 2 cm offset the
    # engage ramp is still bringing it there.)
    hold = handles.holds["remote_reference_pose"]
    ref = hold.get_output_port().Eval(hold.GetMyContextFromRoot(sim.get_context()))
    p, q = mapping.forward(logs["local_ee_pose"][-1, :3], logs["local_ee_pose"][-1, 3:])
    assert np.linalg.norm(ref[:3] - p) < 5e-3


def test_config_yaml_round_trip_and_validation():
    config = BilateralTeleopConfig()
    config.remote.obstacles = [
        BoxConfig(size=[0.1, 0.2, 0.3], pose=PoseConfig(xyz=[0.5, 0.0, 0.1]))
    ]
    config.remote.base = PoseConfig(xyz=[0.1, 0.0, 0.0], rpy_deg=[0.0, 0.0, 30.0])

    config.local.valves = [ValveConfig(pose=PoseConfig(xyz=[0.6, 0.0, 0.2]), name="v")]
    config.local.valves[0].params.friction_torque = 0.5
    config.local.with_table = False
    text = yaml_dump_typed(config)
    back = yaml_load_typed(schema=BilateralTeleopConfig, data=text)
    assert back == config
    partial = yaml_load_typed(
        schema=BilateralTeleopConfig,
        data="remote: {gains: {kp: 500.0}}\noperator: {max_force: 20.0}",
    )
    assert partial.remote.gains.kp == 500.0 and partial.operator.max_force == 20.0
    assert partial.local.gain_scale == pytest.approx(0.1)
    bad = BilateralTeleopConfig(reference_period=0.0105)
    with pytest.raises(ValueError, match="multiple of time_step"):
        MakeBilateralTeleopDiagram(bad, IDENTITY)
    with pytest.raises(ValueError, match="q0"):
        MakeBilateralTeleopDiagram(BilateralTeleopConfig(local=SideConfig(q0=[0.0] * 6)), IDENTITY)
    with pytest.raises(ValueError, match="3D Mapping"):
        MakeBilateralTeleopDiagram(BilateralTeleopConfig(), DirectMapping.identity(2))


def test_valves_and_extensions_are_added_and_logged():
    from drake_teleop.world.world import SceneExtension

    calls = []

    class Recorder(SceneExtension):
        def add_to_plant(self, side, plant, side_config):
            calls.append(("plant", side, plant.is_finalized()))

        def connect(self, side, builder, plant, loggers):
            calls.append(("connect", side, plant.is_finalized()))

    config = BilateralTeleopConfig()
    config.remote.valves = [
        ValveConfig(pose=PoseConfig(xyz=[0.6, 0.2, 0.1], rpy_deg=[0.0, -90.0, 0.0]))
    ]
    config.remote.obstacles = [
        BoxConfig(size=[0.1, 0.1, 0.1], pose=PoseConfig(xyz=[0.6, -0.3, 0.05]))
    ]
    handles = MakeBilateralTeleopDiagram(config, IDENTITY, extensions=[Recorder()])
    assert calls == [
        ("plant", "local", False),
        ("plant", "remote", False),
        ("connect", "local", True),
        ("connect", "remote", True),
    ]
    assert len(handles.valves["remote"]) == 1 and handles.valves["local"] == []
    # The valve's moving parts never collide with the world-fixed table and obstacles
    # (the surface a valve is mounted on); the fingers that turn them still do.
    plant = handles.plants["remote"]
    inspector = handles.scene_graphs["remote"].model_inspector()
    moving = plant.GetCollisionGeometriesForBody(
        plant.GetBodyByName("valve_handle", handles.valves["remote"][0].instance)
    )
    fixed = plant.GetCollisionGeometriesForBody(plant.world_body())
    finger = plant.GetCollisionGeometriesForBody(
        plant.GetBodyByName("panda_leftfinger", handles.robots["remote"].hand)
    )
    assert len(moving) >= 2 and len(fixed) == 2 and finger
    assert all(inspector.CollisionFiltered(a, b) for a in moving for b in fixed)
    assert not any(inspector.CollisionFiltered(a, b) for a in finger for b in moving + fixed)
    sim = handles.create_simulator()
    handles.valves["remote"][0].joint.set_angle(
        handles.plants["remote"].GetMyMutableContextFromRoot(sim.get_mutable_context()), 0.3
    )
    sim.AdvanceTo(0.2)
    logs = logs_to_dict(handles, sim.get_context())
    assert "remote_valve0_angle" not in logs  # one naming scheme: the valve state
    angle, rate = logs["remote_valve0_state"].T
    # Friction holds the untouched valve where it was put.
    assert angle[-1] == pytest.approx(0.3, abs=1e-3)
    assert abs(rate[-1]) < 1e-2


@pytest.mark.slow
def test_bilateral_command_writes_outputs_and_refuses_to_overwrite(tmp_path, capsys):
    import json

    from drake_teleop.cli.main import main

    out = tmp_path / "run"
    assert main(["bilateral", "--duration", "0.3", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "real-time factor" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["simulated_s"] == 0.3 and summary["real_time_factor"] > 0
    assert summary["mapping_evaluations"] >= 60  # two mappings at 100 Hz for 0.3 s
    for name in ("ee_trajectories.png", "operator_force.png"):
        assert (out / name).stat().st_size > 1000
    before = (out / "summary.json").read_bytes()
    assert main(["bilateral", "--duration", "0.3", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "summary.json").read_bytes() == before


def test_meshcat_shows_both_worlds():
    from pydrake.geometry import Meshcat

    meshcat = Meshcat()
    handles = MakeBilateralTeleopDiagram(BilateralTeleopConfig(), IDENTITY, meshcat=meshcat)
    sim = handles.create_simulator()
    sim.AdvanceTo(0.05)
    # Paths are relative to Meshcat's /drake root; valve_run's replay recorder relies on
    # these prefixes.
    for side in ("local", "remote"):
        assert meshcat.HasPath(f"drake/{side}/{side}/panda"), side  # <prefix>/<model>
    names = [s.get_name() for s in handles.diagram.GetSystems()]
    assert sum("meshcat_visualizer" in n for n in names) == 2


def test_every_subsystem_named_ports_exported_rates_and_logged_signals():
    config = BilateralTeleopConfig()
    handles = MakeBilateralTeleopDiagram(config, IDENTITY, script=demo_script(config))
    names = [s.get_name() for s in handles.diagram.GetSystems()]
    # Named by us: no empty or Drake-default (address-based) names, no duplicates.
    assert all(n and not n.startswith("drake/") for n in names), names
    assert len(set(names)) == len(names)
    assert all(s.get_name() in names for s in handles.systems.values())
    d = handles.diagram
    exported = {d.get_output_port(i).get_name() for i in range(d.num_output_ports())}
    loggers = set(handles.loggers)
    for side in ("local", "remote"):
        for what in ("ee_pose", "ee_velocity", "reference_pose", "reference_velocity"):
            assert f"{side}_{what}" in exported and f"{side}_{what}" in loggers
        assert f"{side}_gripper_width" in exported and f"{side}_gripper_width" in loggers
        # 1 kHz discrete plants.
        assert handles.plants[side].time_step() == pytest.approx(1e-3)
    assert {"operator_wrench", "gripper_command"} <= exported & loggers
    # Every reference path passes a 100 Hz hold.
    assert set(handles.holds) == {
        "local_reference_pose",
        "local_reference_velocity",
        "remote_reference_pose",
        "remote_reference_velocity",
        "remote_gripper_command",
    }
    for hold in handles.holds.values():
        assert hold.period() == pytest.approx(0.01)


def test_bilateral_command_takes_a_yaml_config_and_a_saved_mapping(tmp_path):
    import json

    from drake_teleop.cli.main import main

    config_path = tmp_path / "config.yaml"
    config_path.write_text(yaml_dump_typed(BilateralTeleopConfig(reference_period=0.02)))
    mapping_path = IterativeMapping.fit(*_fit_data()).save(tmp_path / "m.npz")
    out = tmp_path / "run"
    args = ["bilateral", "--duration", "0.2", "--out", str(out), "--no-plots"]
    assert main([*args, "--config", str(config_path), "--mapping", str(mapping_path)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mapping"] == "iterative"
    # Two mappings behind 50 Hz holds for 0.2 s: about 2 x 11 evaluations (2 x 21 at 100 Hz).
    assert 18 <= summary["mapping_evaluations"] <= 26
    assert not list(out.glob("*.png"))
