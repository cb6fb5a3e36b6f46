"""The valve-turning experiment: scenes, script, metrics, and simulated valve tasks.

The one-valve tasks of all three methods run once, through the CLI's main function, into
a temporary folder (module fixture); the tests then check its summary.json, logs and
figures. Those runs, the four-valve task and the NN trainings are the slow tests.
"""

import json

import numpy as np
import pytest

from drake_teleop.cli import main as cli
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import script as valve_script
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.metrics import (
    SUMMARY_KEYS,
    summarize,
    trial_metrics,
)
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import SceneError
from drake_teleop.tasks.valve.scene.geometry import grasp_poses, grasp_transforms, valve_transforms

#: Bounds the one-valve tasks must stay within (measured: mean ~1.6 N, peak ~7 N).
FORCE_MEAN_BOUND_N = 3.0
FORCE_PEAK_BOUND_N = 15.0


@pytest.fixture(scope="module")
def one_valve_run(tmp_path_factory):
    """``drake-teleop valve --valves 1 --trials 1 --meshcat`` for all three methods."""
    out = tmp_path_factory.mktemp("valve_run")
    cache = tmp_path_factory.mktemp("cache")
    mp = pytest.MonkeyPatch()
    mp.setenv("DRAKE_TELEOP_CACHE", str(cache))
    try:
        rc = cli.main(
            [
                "valve",
                "--valves",
                "1",
                "--trials",
                "1",
                "--seed",
                "3",
                "--out",
                str(out),
                "--force",
                "--meshcat",
            ]
        )
    finally:
        mp.undo()
    assert rc == 0
    return out, json.loads((out / "summary.json").read_text()), cache


# ----- scenes ---------------------------------------------------------------------------


def test_shipped_scenes_load_and_differ():
    assert {"default", "large"} <= set(valve_scene.scene_names())
    for name in valve_scene.scene_names():
        scene = valve_scene.load_scene(name)
        local, remote = grasp_poses(scene)
        assert len(local) == len(remote) == 4
        dp = np.linalg.norm(local.positions - remote.positions, axis=1)
        from drake_teleop.mappings import quaternion as quat

        dq = np.rad2deg(quat.angle(local.quaternions, remote.quaternions))
        assert dp.min() > 0.03, name  # several centimetres
        assert dq.min() > 10.0, name  # tens of degrees
    large = grasp_poses(valve_scene.load_scene("large"))
    default = grasp_poses(valve_scene.load_scene("default"))

    def spread(poses):
        return np.linalg.norm(poses[0].positions - poses[1].positions, axis=1).mean()

    assert spread(large) > spread(default)


def test_scene_file_round_trip(tmp_path):
    scene = valve_scene.load_scene("default")
    path = valve_scene.save_scene(scene, tmp_path / "s.yaml")
    again = valve_scene.load_scene(path)
    assert again == scene
    with pytest.raises(FileExistsError):
        valve_scene.save_scene(scene, path)


def test_bad_scenes_are_rejected(tmp_path):
    with pytest.raises(SceneError, match="unknown valve scene"):
        valve_scene.load_scene("no_such_scene")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nturn_deg: [1, 2]\n")
    with pytest.raises(SceneError, match="not a valid valve scene"):
        valve_scene.load_scene(bad)
    scene = valve_scene.load_scene("default")
    scene.remote.valves[1].xyz = list(scene.remote.valves[0].xyz)
    with pytest.raises(SceneError, match="apart"):
        check_scene(scene)
    scene = valve_scene.load_scene("default")
    scene.local.valves[0].xyz = [0.5, 0.0, 0.9]
    with pytest.raises(SceneError, match="comfortable workspace"):
        check_scene(scene)
    scene = valve_scene.load_scene("default")
    scene.remote.valves.pop()
    with pytest.raises(SceneError, match="same number"):
        check_scene(scene)


def test_scenes_are_checked_against_each_sides_robot_workspace():
    from drake_teleop.robots import load_robot

    scene = valve_scene.load_scene("default")
    scene.remote.block.xyz[2] += 0.15  # remote grasp points at z ~0.54 m
    check_scene(scene)  # inside the Panda's box (z up to 0.65 m)
    with pytest.raises(SceneError, match="arm6 robot's comfortable workspace"):
        check_scene(scene, {"remote": load_robot("arm6")})  # z up to 0.50 m
    check_scene(scene, {"local": load_robot("arm6")})  # the local side is as before


def test_trials_are_reproducible_and_vary():
    a, b = valve_trials.sample_trials(4, seed=7), valve_trials.sample_trials(4, seed=7)
    assert a == b
    assert len({t.operator_speed_scale for t in a}) == 4
    assert valve_trials.sample_trials(4, seed=8) != a
    scene = valve_scene.load_scene("default")
    moved = valve_trials.perturb_scene(scene, a[0])
    d = np.linalg.norm(np.subtract(moved.remote.valves[0].xyz, scene.remote.valves[0].xyz))
    assert 0 < d < 0.03
    assert scene.remote.valves[0].xyz != moved.remote.valves[0].xyz  # copy, not in place


# ----- the operator's script ------------------------------------------------------------


def test_task_script_turns_each_valve_about_its_axis():
    scene = valve_scene.load_scene("default")
    targets = grasp_transforms(scene, "local")
    goals = valve_script.task_script(targets, scene, valves=[2])
    labels = [g.label for g in goals]
    assert labels == ["pregrasp", "approach", "close", "turn", "turn", "turn", "open", "retreat"]
    assert [g.gripper_closed for g in goals] == [False, False, True, True, True, True, False, False]
    grasp, turned = goals[1].X_WE, goals[5].X_WE
    # Same point, turned by turn_deg about the valve axis (the grasp frame's z).
    assert np.allclose(grasp.translation(), turned.translation())
    R = grasp.rotation().inverse().multiply(turned.rotation())
    angle_axis = R.ToAngleAxis()
    assert np.isclose(np.rad2deg(angle_axis.angle()), scene.turn_deg)
    assert np.allclose(np.abs(angle_axis.axis()), [0, 0, 1], atol=1e-9)
    # And that equals the grasp of the valve turned by turn_deg.
    expected = grasp_transforms(scene, "local", np.deg2rad(scene.turn_deg))[2]
    assert turned.IsNearlyEqualTo(expected, 1e-9)
    fast = valve_script.task_script(targets, scene, valves=[2], speed_scale=2.0)
    assert np.isclose(fast[0].duration_s, goals[0].duration_s / 2)
    with pytest.raises(ValueError, match="out of range"):
        valve_script.task_script(targets, scene, valves=[4])


def test_direct_operator_aims_at_remote_valves_through_the_base_transform():
    scene = valve_scene.load_scene("default")
    scene.remote.base.xyz = [0.1, -0.2, 0.0]
    scene.remote.base.rpy_deg = [0.0, 0.0, 15.0]
    mapping = valve_fits.direct_mapping(scene)
    for X_l, X_r in zip(
        valve_script.operator_targets("direct", scene),
        grasp_transforms(scene, "remote"),
        strict=True,
    ):
        p, q = mapping.forward(X_l.translation(), X_l.rotation().ToQuaternion().wxyz())
        assert np.allclose(p, X_r.translation(), atol=1e-12)
        from drake_teleop.mappings import quaternion as quat

        assert quat.angle(q, X_r.rotation().ToQuaternion().wxyz()) < 1e-9


@pytest.mark.slow
def test_nn_mapping_is_cached_and_never_overwritten(tmp_path):
    scene = valve_scene.load_scene("default")
    settings = {"max_seconds": 30.0}
    m1, info1 = valve_fits.fit_mapping("nn", scene, cache_dir=tmp_path, nn_settings=settings)
    assert not info1["cached"]
    path = tmp_path / info1["path"].split("/")[-1]
    assert path.is_file()
    stamp = path.stat().st_mtime_ns
    m2, info2 = valve_fits.fit_mapping("nn", scene, cache_dir=tmp_path, nn_settings=settings)
    assert info2["cached"] and path.stat().st_mtime_ns == stamp
    p = grasp_poses(scene)[0].positions
    assert np.allclose(
        m1.forward(p, grasp_poses(scene)[0].quaternions)[0],
        m2.forward(p, grasp_poses(scene)[0].quaternions)[0],
    )
    # A different scene is not served the first scene's mapping: it trains its own, which
    # meets its own grasp poses, and the first file stays as it was.
    other = valve_trials.perturb_scene(scene, valve_trials.sample_trials(1, seed=1)[0])
    m3, info3 = valve_fits.fit_mapping("nn", other, cache_dir=tmp_path, nn_settings=settings)
    assert not info3["cached"] and info3["path"] != info1["path"]
    assert sorted(tmp_path.iterdir()) == sorted([path, tmp_path / info3["path"].split("/")[-1]])
    assert path.stat().st_mtime_ns == stamp
    local, remote = grasp_poses(other)
    p2, _ = m3.forward(local.positions, local.quaternions)
    assert np.linalg.norm(p2 - remote.positions, axis=1).mean() <= 1e-3


def test_unconverged_nn_mapping_is_not_cached(tmp_path):
    # A fit cut short (here by a step budget; in practice by max_seconds on a busy machine)
    # must not be served to later runs as if it were the scene's mapping.
    scene = valve_scene.load_scene("default")
    settings = {"max_steps": 5}
    for _ in range(2):
        with pytest.warns(RuntimeWarning, match="max_steps=5"):
            m, info = valve_fits.fit_mapping("nn", scene, cache_dir=tmp_path, nn_settings=settings)
        assert not m.fit_report.converged
        assert not info["cached"] and info["path"] is None
    assert list(tmp_path.iterdir()) == []


def test_make_config_puts_the_block_and_valves_in_the_side_configs():
    from drake_teleop.tasks.valve.trial_setup import BLOCK_NAME, make_config

    scene = valve_scene.load_scene("default")
    trial = valve_trials.TrialParams(valve_friction_scale=1.2)
    mapping = valve_fits.direct_mapping(scene)
    config, _ = make_config(scene, "iterative", mapping, trial)
    for side in ("local", "remote"):
        cfg, sc = getattr(config, side), getattr(scene, side)
        assert [b.name for b in cfg.obstacles] == [BLOCK_NAME]
        assert cfg.obstacles[0].size == sc.block_size
        assert cfg.obstacles[0].pose.transform().IsNearlyEqualTo(sc.block.transform(), 1e-12)
        assert [v.name for v in cfg.valves] == ["valve0", "valve1", "valve2", "valve3"]
        for v, X_WV in zip(cfg.valves, valve_transforms(scene, side), strict=True):
            assert v.pose.transform().IsNearlyEqualTo(X_WV, 1e-12)
            assert np.isclose(v.params.friction_torque, 1.2 * scene.valve.friction_torque)
            assert v.params.damping == scene.valve.damping
    direct, _ = make_config(scene, "direct", mapping, trial)
    assert direct.local.valves == [] and direct.local.obstacles == []  # removed, as the paper
    assert len(direct.remote.valves) == 4 and len(direct.remote.obstacles) == 1
    with pytest.raises(ValueError, match="valve_friction_scale"):
        make_config(
            scene, "iterative", mapping, valve_trials.TrialParams(valve_friction_scale=-1.0)
        )


# ----- metrics --------------------------------------------------------------------------


def test_trial_metrics_on_synthetic_arrays():
    t = np.linspace(0, 10, 101)
    force = np.zeros((101, 3))
    force[:, 0] = 2.0
    force[60:, 0] = 4.0  # after t_end = 5, must not count
    angles = np.tile(np.deg2rad([90.0, 80.0]), (101, 1))
    a = {
        "t": t,
        "p_local": np.zeros((101, 3)),
        "p_remote": np.zeros((101, 3)),
        "p_ref": np.full((101, 3), 0.001),
        "v_remote": np.tile([0.3, 0.4, 0.0], (101, 1)),
        "force": force,
        "local_angles": np.full((101, 2), np.nan),
        "remote_angles": angles,
        "tau_ratio": np.full(101, 0.5),
    }
    m = trial_metrics(a, t_end=5.0, valves=[0])
    assert m["duration_s"] == 5.0
    assert np.isclose(m["force_mean_n"], 2.0) and np.isclose(m["force_std_n"], 0.0)
    assert np.isclose(m["peak_remote_speed_mps"], 0.5)
    assert np.isclose(m["tracking_error_m"], np.sqrt(3) * 1e-3)
    assert m["all_remote_turned"]  # only valve 0 was in the task
    assert m["local_valve_angles_deg"] == [None, None]
    assert not trial_metrics(a, t_end=5.0)["all_remote_turned"]
    s = summarize("iterative", [{**m, "mapping_eval_ms": 0.1, "real_time_factor": 1.0}])
    assert set(SUMMARY_KEYS) <= set(s)


# ----- simulated tasks ------------------------------------------------------------------


@pytest.mark.slow
def test_summary_json_has_every_key(one_valve_run):
    out, summary, _ = one_valve_run
    assert set(summary["methods"]) == set(valve_fits.METHODS)
    for method, entry in summary["methods"].items():
        missing = set(SUMMARY_KEYS) - set(entry)
        assert not missing, (method, missing)
        assert entry["method"] == method and entry["trials"] == 1
        for key in ("duration_s", "interaction_force_n"):
            assert set(entry[key]) >= {"mean", "std"}
        assert len(entry["remote_valve_angles_deg"]) == 1
        assert len(entry["remote_valve_angles_deg"][0]) == 4
        assert len(entry["local_valve_angles_deg"][0]) == 4
        assert entry["mapping_eval_ms"]["mean"] > 0
        assert entry["real_time_factor"]["mean"] > 0
    for name in (
        "fig6_iterative.png",
        "fig6_nn.png",
        "fig6_direct.png",
        "valve_angles.png",
        "operator_force.png",
    ):
        assert (out / name).stat().st_size > 10_000, name
    for method in valve_fits.METHODS:  # the self-contained Meshcat replays
        html = (out / f"replay_{method}.html").read_text()
        assert len(html) > 100_000 and "set_animation" in html
    logs = np.load(out / "logs" / "iterative_trial0.npz")
    assert logs["remote_valve0_state"].shape[1] == 2
    assert logs["arrays_force"].shape[1] == 3


@pytest.mark.parametrize("method", valve_fits.METHODS)
@pytest.mark.slow
def test_one_valve_task(one_valve_run, method):
    _, summary, _ = one_valve_run
    trial = summary["trial_metrics"][method][0]
    assert trial["done"]
    assert trial["remote_valve_angles_deg"][0] >= 85.0
    # The valves not in the task stay where they were.
    assert max(abs(a) for a in trial["remote_valve_angles_deg"][1:]) < 2.0
    if method == "direct":
        assert trial["local_valve_angles_deg"] == [None] * 4  # removed, as in the paper
    else:
        assert trial["local_valve_angles_deg"][0] >= 85.0
    assert trial["force_mean_n"] < FORCE_MEAN_BOUND_N
    assert trial["force_max_n"] < FORCE_PEAK_BOUND_N
    # The controllers saturate at the limits; below 1 means no joint ever needed more.
    assert trial["max_torque_ratio"] < 1.0
    assert trial["tracking_error_m"] < 0.01


@pytest.mark.slow
def test_one_valve_task_panda_local_arm6_remote(tmp_path):
    """Heterogeneous teleoperation: the operator guides the local Panda, the remote robot is
    arm6 (6 joints, a spherical wrist, no null space); the remote valve still turns."""
    out = tmp_path / "mixed"
    argv = ["valve", "--method", "iterative", "--valves", "1", "--trials", "1", "--seed", "3"]
    assert cli.main([*argv, "--remote-robot", "arm6", "--no-plots", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robots"] == {"local": "panda", "remote": "arm6"}
    trial = summary["trial_metrics"]["iterative"][0]
    assert trial["done"] and trial["timeouts"] == 0
    assert trial["remote_valve_angles_deg"][0] >= 85.0
    assert max(abs(a) for a in trial["remote_valve_angles_deg"][1:]) < 2.0
    assert trial["local_valve_angles_deg"][0] >= 85.0
    assert trial["force_mean_n"] < FORCE_MEAN_BOUND_N
    assert trial["force_max_n"] < FORCE_PEAK_BOUND_N
    assert trial["max_torque_ratio"] < 1.0  # against arm6's own limits on the remote side
    assert trial["tracking_error_m"] < 0.01
    logs = np.load(out / "logs" / "iterative_trial0.npz")
    assert logs["remote_arm_state"].shape[1] == 12 and logs["local_arm_state"].shape[1] == 14


def test_cli_refuses_a_non_empty_out_folder(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("user data")
    assert cli.main(["valve", "--out", str(tmp_path), "--trials", "1"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (tmp_path / "keep.txt").read_text() == "user data"


@pytest.mark.slow
def test_four_valve_task_iterative():
    from drake_teleop.tasks.valve.trial import run_trial

    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(2, seed=11)[1]  # a perturbed trial, not the nominal one
    metrics, arrays, _ = run_trial(scene, "iterative", trial)
    assert metrics["done"] and metrics["timeouts"] == 0
    assert min(metrics["remote_valve_angles_deg"]) >= 85.0, metrics["remote_valve_angles_deg"]
    assert min(metrics["local_valve_angles_deg"]) >= 85.0
    assert metrics["max_torque_ratio"] < 1.0
    assert metrics["force_mean_n"] < FORCE_MEAN_BOUND_N
    # The valves turn one after the other, in the script's order.
    reached = [np.argmax(arrays["remote_angles"][:, i] > np.deg2rad(45)) for i in range(4)]
    assert reached == sorted(reached)
