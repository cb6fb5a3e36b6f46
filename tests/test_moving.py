"""Blocks that move during the task: scene events, the servoed block in the
plant, and a one-valve task whose remote block moves (the mapping re-fitted online)."""

import copy

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.mappings import DirectMapping
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.experiment_config import (
    OutputConfig,
    SceneChoiceConfig,
    ValveExperimentConfig,
)
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import SceneError, SceneEventConfig
from drake_teleop.tasks.valve.scene.geometry import (
    base_transform,
    grasp_poses,
    grasp_transforms,
    moving_box_config,
    transforms_to_poses,
    valve_transforms,
)
from drake_teleop.tasks.valve.trial import run_trial
from drake_teleop.tasks.valve.trial_setup import make_config
from drake_teleop.world.moving_box import (
    box_transform,
    path_state,
)


def _event(**kw):
    args = dict(time_s=0.2, side="remote", duration_s=0.5)
    args.update(kw)
    block = args.pop("block", PoseConfig([-0.06, 0.0, 0.0], [0.0, 0.0, 15.0]))
    return SceneEventConfig(block=block, **args)


def test_moving_scenes_load_and_bad_events_are_rejected():
    for name in ("moving", "moving_local"):
        scene = valve_scene.load_scene(name)
        assert len(scene.events) == 1
    scene = valve_scene.load_scene("default")
    cases = [
        ([_event(side="left")], "events\\[0\\].side"),
        ([_event(block=PoseConfig([0.0, 0.0, 0.05], [0.0, 0.0, 0.0]))], "horizontal plane"),
        ([_event(block=PoseConfig([0.0, 0.0, 0.0], [5.0, 0.0, 0.0]))], "horizontal plane"),
        ([_event(), _event(time_s=0.5)], "not overlapping"),
        ([_event(duration_s=0.0)], "duration_s must be > 0"),
        ([_event(block=PoseConfig([0.06, 0.0, 0.0], [0.0, 0.0, 15.0]))], "after the events"),
    ]
    for events, match in cases:
        bad = copy.deepcopy(scene)
        bad.events = events
        with pytest.raises(SceneError, match=match):
            check_scene(bad)


def test_block_path_ends_where_the_event_says():
    scene = valve_scene.load_scene("default")
    scene.events = [_event()]
    mb = moving_box_config(scene, "remote")
    X_WK0 = scene.remote.block.transform()
    expected = X_WK0.multiply(
        RigidTransform(RotationMatrix.MakeZRotation(np.deg2rad(15.0)), [-0.06, 0.0, 0.0])
    )
    X_end = box_transform(mb, 10.0)
    assert np.allclose(X_end.GetAsMatrix4(), expected.GetAsMatrix4(), atol=1e-12)
    assert np.allclose(box_transform(mb, 0.1).GetAsMatrix4(), X_WK0.GetAsMatrix4())
    # Minimum jerk: at rest at both ends, peak speed 1.875 x the mean at the middle.
    assert np.allclose(path_state(mb, 0.2)[3:], 0) and np.allclose(path_state(mb, 0.7)[3:], 0)
    q_end = path_state(mb, 1.0)[:3]
    assert path_state(mb, 0.45)[5] == pytest.approx(1.875 * q_end[2] / 0.5)
    # The valves ride on the block.
    for X_V, X_V0 in zip(
        valve_transforms(scene, "remote", t=1.0),
        valve_transforms(scene, "remote"),
        strict=True,
    ):
        X_KV = X_WK0.inverse().multiply(X_V0)
        assert np.allclose(X_V.GetAsMatrix4(), expected.multiply(X_KV).GetAsMatrix4())


@pytest.mark.slow
def test_the_plant_moves_the_block_and_its_valves_along_the_path():
    from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram

    scene = valve_scene.load_scene("default")
    scene.events = [_event()]
    config, _ = make_config(
        scene,
        "iterative",
        DirectMapping([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        valve_trials.TrialParams(),
    )
    assert config.local.moving_box == [] and len(config.remote.moving_box) == 1
    handles = MakeBilateralTeleopDiagram(
        config, DirectMapping([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    )
    sim = handles.create_simulator()
    sim.AdvanceTo(0.9)
    plant = handles.plants["remote"]
    pc = plant.GetMyContextFromRoot(sim.get_context())
    for v, X_ref in zip(
        handles.valves["remote"], valve_transforms(scene, "remote", t=0.9), strict=True
    ):
        X = v.valve_frame.CalcPoseInWorld(pc)
        assert np.linalg.norm(X.translation() - X_ref.translation()) < 1e-3
        dR = X.rotation().inverse().multiply(X_ref.rotation())
        assert np.rad2deg(dR.ToAngleAxis().angle()) < 0.2
    # The local valves of this scene stay welded where they were.
    lc = handles.plants["local"].GetMyContextFromRoot(sim.get_context())
    X0 = valve_transforms(scene, "local")[0]
    X = handles.valves["local"][0].valve_frame.CalcPoseInWorld(lc)
    assert np.allclose(X.GetAsMatrix4(), X0.GetAsMatrix4(), atol=1e-9)


#: One valve, the NN cache left alone.
_ONE_VALVE = ValveExperimentConfig(
    scene=SceneChoiceConfig(valves=1), output=OutputConfig(use_cache=False)
)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["iterative", "direct"])
def test_one_valve_task_after_the_remote_block_moved(method):
    """The remote block moves 6 cm / 15 degrees while the operator heads for valve 0: the
    mapping is re-fitted from the estimates (iterative), or the operator re-aims
    (direct), and the remote valve still turns."""
    scene = valve_scene.load_scene("default")
    scene.events = [_event(time_s=0.3, duration_s=1.0)]
    metrics, _, _ = run_trial(scene, method, valve_trials.TrialParams(), _ONE_VALVE)
    assert metrics["done"] and metrics["timeouts"] == 0
    assert metrics["remote_valve_angles_deg"][0] >= 85.0
    if method == "direct":
        assert "refits" not in metrics
        return
    assert metrics["refits"] >= 1 and all(metrics["refit_converged"])
    for lat, wall in zip(metrics["refit_latency_ms"], metrics["refit_wait_wall_ms"], strict=True):
        assert lat >= wall
    assert metrics["estimator"]["rate_hz"] == 30.0
    assert metrics["refit_worker"] == "thread"
    # The swaps moved the mapped reference by centimetres (the block's 6 cm / 15 degree
    # move), yet added at most 2 mm between two 1 ms ticks: a seamless swap.
    assert metrics["max_swap_shift_m"] > 0.02
    assert 0.0 < metrics["max_swap_step_m"] <= 2e-3
    assert metrics["max_swap_step_m"] <= metrics["max_swap_step_per_update_m"]


@pytest.mark.slow
def test_operator_waits_at_the_pregrasp_until_the_swap_is_over():
    """The block moves late (1.6-2.1 s), as the operator reaches valve 0's pre-grasp
    (~2 s): it holds there while the updater is busy and approaches only after the last
    swap has blended in; the valve still turns."""
    scene = valve_scene.load_scene("default")
    scene.events = [_event(time_s=1.6, duration_s=0.5)]
    metrics, _, logs = run_trial(scene, "iterative", valve_trials.TrialParams(), _ONE_VALVE)
    assert metrics["done"] and metrics["timeouts"] == 0
    assert metrics["remote_valve_angles_deg"][0] >= 85.0
    assert metrics["operator_wait_s"] > 0.1
    # Waypoint 0 is the pre-grasp; waypoint 1 (the approach) starts after every swap.
    t, k = logs["operator_waypoint_t"], logs["operator_waypoint"][:, 0]
    t_approach = t[np.argmax(k >= 1)]
    blend = metrics["updater"]["blend_s"]
    assert t_approach >= max(metrics["refit_t_available_s"]) + blend - 1e-6
    assert t_approach >= 2.1  # the block's move ends


def test_operator_aims_at_the_valves_where_they_are_when_it_gets_there():
    from drake_teleop.tasks.valve import script as valve_script

    scene = valve_scene.load_scene("moving")  # the remote block moves after valve 1
    goals = valve_script.task_script(valve_script.operator_targets("direct", scene), scene)
    times = valve_script.valve_end_times(goals, 4)
    assert times[1] < scene.events[0].time_s < times[2]
    aimed = valve_script.operator_targets("direct", scene, times)
    X = base_transform(scene)
    before = grasp_transforms(scene, "remote")
    after = grasp_transforms(scene, "remote", t=100.0)
    for i in range(4):
        want = (before if i < 2 else after)[i].translation()
        assert np.allclose(X.multiply(aimed[i]).translation(), want, atol=1e-12)
        assert np.linalg.norm(after[i].translation() - before[i].translation()) > 0.02


def test_swap_steps_of_a_hand_held_still():
    """One swap between two mappings, the local hand still at grasp 0: the swap's part of
    the reference is s(t) D with D the two mappings' difference there, so its largest
    step per tick is D times the smoothstep's peak slope (1.5 / window) times the tick,
    and it ends at |D|."""
    from drake_teleop.mappings import IterativeMapping
    from drake_teleop.refit.online_refit import swap_steps

    local, remote = grasp_poses(valve_scene.load_scene("moving"))
    moved = transforms_to_poses(
        grasp_transforms(valve_scene.load_scene("moving"), "remote", t=100.0)
    )
    old, new = IterativeMapping.fit(local, remote), IterativeMapping.fit(local, moved)
    x = np.concatenate([local.positions[0], local.quaternions[0]])
    t = np.arange(0.0, 3.0, 0.01)
    D = np.linalg.norm(
        new.forward(x[None, :3], x[None, 3:])[0] - old.forward(x[None, :3], x[None, 3:])[0]
    )
    assert D > 0.03
    out = swap_steps([(1.0, old, new)], 0.5, t, np.tile(x, (len(t), 1)))
    assert out["max_swap_shift_m"] == pytest.approx(D, rel=1e-9)
    assert out["max_swap_step_m"] == pytest.approx(D * 1.5 * 0.001 / 0.5, rel=1e-3)
    assert out["max_swap_step_per_update_m"] == pytest.approx(D * 1.5 * 0.01 / 0.5, rel=2e-3)
    assert swap_steps([], 0.5, t, np.tile(x, (len(t), 1)))["max_swap_step_m"] is None
