"""Orientation-free points (via-points) in the fit data, the `viapoint` scene, and valves
described by three points."""

import numpy as np
import pytest

from drake_teleop.mappings import (
    FlowMapping,
    IterativeMapping,
    MappingInputError,
    Poses,
)
from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.poses import check_fit_data
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import script as valve_script
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import SceneError
from drake_teleop.tasks.valve.scene.geometry import (
    base_transform,
    fit_poses,
    grasp_poses,
    grasp_transforms,
)

#: Three oriented points and one via-point (last) whose "orientation target" is 100 degrees
#: off: with weight 0 the fits must ignore it, with weight 1 they would have to meet it.
A = np.array([[0.50, 0.10, 0.30], [0.50, -0.10, 0.30], [0.62, 0.0, 0.32], [0.55, 0.0, 0.45]])
B = A + np.array([[0.02, 0.01, 0.0], [-0.01, 0.03, 0.01], [0.0, -0.02, 0.02], [0.03, 0.03, 0.0]])
QA = np.tile(quat.IDENTITY, (4, 1))
QB = quat.exp(np.array([[0.0, 0.0, 0.2], [0.1, 0.0, 0.0], [0.0, 0.15, 0.0], [0.0, 0.0, 0.87]]))
W = np.array([1.0, 1.0, 1.0, 0.0])


def _fit(cls, weights, **kw):
    return cls.fit(Poses(A, QA, weights), Poses(B, QB, weights), **kw)


def test_orientation_weights_are_validated():
    with pytest.raises(MappingInputError, match=r"orientation_weights must have shape \(4,\)"):
        Poses(A, QA, [1.0, 0.0])
    with pytest.raises(MappingInputError, match=r"orientation_weights\[1\] = 2"):
        Poses(A, QA, [1.0, 2.0, 1.0, 1.0])
    with pytest.raises(MappingInputError, match="orientation_weights contains a non-finite"):
        Poses(A, QA, [1.0, np.nan, 1.0, 1.0])
    with pytest.raises(MappingInputError, match="orientation weight 0 on the local side"):
        check_fit_data(Poses(A, QA, W), Poses(B, QB))
    assert Poses(A).orientation_weights.tolist() == [1.0] * 4
    assert Poses(A, QA, W).oriented.tolist() == [True, True, True, False]


def test_a_free_point_may_share_its_place_with_an_oriented_one():
    p = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
    q2 = quat.exp(np.array([[0.0, 0.0, 0.3], [0.0, 0.0, -0.3], [0.0, 0.0, 0.0]]))
    with pytest.raises(MappingInputError, match="different remote targets"):
        check_fit_data(Poses(p), Poses(p, q2))
    check_fit_data(Poses(p, None, [1, 0, 1]), Poses(p, q2, [1, 0, 1]))  # no conflict


@pytest.mark.parametrize(
    "cls, kw",
    [
        (IterativeMapping, {}),
        # Two trainings of a few seconds each.
        pytest.param(FlowMapping, {"progress": False, "max_steps": 3000}, marks=pytest.mark.slow),
    ],
)
def test_fits_ignore_the_orientation_of_free_points(cls, kw):
    free = _fit(cls, W, **kw)
    r = free.fit_report
    assert r.converged
    p2, q2 = free.forward(A, QA)
    ep = np.linalg.norm(p2 - B, axis=1)
    eq = quat.angle(q2, QB)
    # The via-point is met in position like the others ...
    assert ep.mean() <= 1e-3 and ep[3] < 3e-3
    # ... its orientation is not constrained (the 100 degree target is not met), and the
    # report's orientation error is the mean over the three oriented points only.
    assert eq[3] > 0.5
    assert r.orientation_error_rad == pytest.approx(eq[:3].mean(), rel=1e-9)
    assert eq[:3].mean() <= 0.025
    # The mapping still gives a unit orientation everywhere, the via-point included.
    assert np.allclose(np.linalg.norm(q2, axis=1), 1.0)
    # With weight 1 the same fit has to meet that orientation too: the weight is honoured.
    oriented = _fit(cls, np.ones(4), **kw)
    _, q2o = oriented.forward(A, QA)
    assert quat.angle(q2o, QB).mean() <= 0.025 + 1e-9
    assert quat.angle(q2o[3:], QB[3:])[0] < 0.1


def test_all_points_free_leaves_the_orientation_alone():
    m = IterativeMapping.fit(Poses(A, QA, np.zeros(4)), Poses(B, QB, np.zeros(4)))
    assert m.fit_report.converged and m.fit_report.extra["rotations"] == 0
    _, q2 = m.forward(A, QA)
    assert np.allclose(quat.angle(q2, QA), 0.0)


# ----- the viapoint scene and feature points ---------------------------------------------


def test_viapoint_scene_fit_data_and_script():
    scene = valve_scene.load_scene("viapoint")
    local, remote = fit_poses(scene)
    assert len(local) == 5 and local.oriented.tolist() == [True] * 4 + [False]
    assert np.allclose(remote.positions[4], scene.via_points[0].remote)
    # The via-point asks for something the grasps alone would not give: a mapping fitted on
    # the four grasps takes the local via-point several centimetres from the remote one.
    grasps_only = IterativeMapping.fit(*grasp_poses(scene))
    p_via = grasps_only.forward(local.positions[4], quat.IDENTITY)[0]
    assert np.linalg.norm(p_via - remote.positions[4]) > 0.04
    goals = valve_script.task_script(
        valve_script.operator_targets("iterative", scene),
        scene,
        valves=[0, 1],
        via_points=valve_script.operator_via_points("iterative", scene),
    )
    labels = [g.label for g in goals]
    k = labels.index("via")
    assert labels[k - 1] == "retreat" and goals[k - 1].valve == 0 and labels[k + 1] == "pregrasp"
    assert np.allclose(goals[k].X_WE.translation(), scene.via_points[0].local)
    # The direct baseline aims at the remote via-point carried back through the bases.
    direct = valve_script.operator_via_points("direct", scene)[0][0]
    X = base_transform(scene)
    assert np.allclose(X.multiply(direct), scene.via_points[0].remote)


def test_bad_via_points_are_rejected():
    scene = valve_scene.load_scene("viapoint")
    scene.via_points[0].after_valve = 4
    with pytest.raises(SceneError, match=r"via_points\[0\].after_valve"):
        check_scene(scene)
    scene = valve_scene.load_scene("viapoint")
    scene.via_points[0].remote = [0.9, 0.0, 0.4]
    with pytest.raises(SceneError, match=r"via_points\[0\].remote .*workspace"):
        check_scene(scene)
    scene = valve_scene.load_scene("viapoint")
    scene.via_points[0].local = grasp_transforms(scene, "local")[1].translation()
    with pytest.raises(SceneError, match="from local valve 1's grasp"):
        check_scene(scene)
    scene = valve_scene.load_scene("viapoint")
    scene.fit_points = "handles"
    with pytest.raises(SceneError, match="fit_points must be one of"):
        check_scene(scene)


def test_three_point_valves_fit_data():
    scene = valve_scene.load_scene("default")
    scene.fit_points = "axis_and_handle_ends"
    local, remote = fit_poses(scene)
    assert len(local) == 12 and local.oriented.all()
    # The two ends of each bar lie handle_length apart, centred on the grasp point.
    g = local.positions[:4]
    ends = local.positions[4:].reshape(4, 2, 3)
    assert np.allclose(np.linalg.norm(ends[:, 0] - ends[:, 1], axis=1), scene.valve.handle_length)
    assert np.allclose(ends.mean(axis=1), g)
    # Default valves' bars lie along the world's x (handle_deg = 180 about a vertical axis).
    assert np.allclose(np.abs(ends[:, 0] - ends[:, 1])[:, 0], scene.valve.handle_length)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["iterative", "nn"])
def test_remote_hand_passes_the_remote_via_point(method):
    """One valve, then the via-point, then home: when the local hand passes the local
    via-point, the remote end effector passes the remote one within 1 cm."""
    from drake_teleop.tasks.valve.experiment_config import (
        SceneChoiceConfig,
        ValveExperimentConfig,
    )
    from drake_teleop.tasks.valve.trial import run_trial

    scene = valve_scene.load_scene("viapoint")
    config = ValveExperimentConfig(scene=SceneChoiceConfig(valves=1))
    _, arrays, _ = run_trial(scene, method, valve_trials.TrialParams(), config)
    v = scene.via_points[0]
    d_local = np.linalg.norm(arrays["p_local"] - v.local, axis=1)
    d_remote = np.linalg.norm(arrays["p_remote"] - v.remote, axis=1)
    k = int(np.argmin(d_local))
    assert d_local[k] < 0.008  # the operator's hand did go through the local via-point
    assert d_remote[k] < 0.01, (d_local[k], d_remote[k])


def test_three_point_valves_turn_the_mapped_bar_with_the_valve():
    """The handle ends in the fit make the position map turn the valve's neighbourhood
    like the valve: the mapped bar's direction error along the turn drops (measured 21 ->
    12 degrees mean on the default scene), while the hand's orientation stays fitted."""
    from drake_teleop.studies.valve_features import compare

    rows = {r[1]: r[4] for r in compare(valve_scene.load_scene("default"), ["iterative"])}
    one, three = rows["grasp"], rows["axis_and_handle_ends"]
    assert three["bar_direction_error"].mean() < 0.75 * one["bar_direction_error"].mean()
    # At angle 0 the ends are fitted points: the mapped bar lies along the remote bar.
    assert np.rad2deg(three["bar_direction_error"][:, 0]).max() < 3.0
    for e in (one, three):
        assert np.rad2deg(e["ee_orientation_error"]).max() < 3.0
