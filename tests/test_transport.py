"""drake-teleop transport: a recorded valve episode moved to new layouts of the valve block
through a fitted mapping or MimicGen's per-segment rigid transforms, executed in physics.

The fast tests check the path transforms on synthetic paths; the slow one records a
one-valve direct episode, transports it with the iterative mapping and the rigid baseline
and loads the transported dataset back with LeRobot.
"""

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from drake_teleop.cli import main as cli
from drake_teleop.mappings import load_mapping
from drake_teleop.recording.dataset import EPISODES_FILE, REPO_ID, read_episode_metadata
from drake_teleop.recording.playback import HandTargetTrajectory
from drake_teleop.robots import load_robot
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve.episodes.transport.layouts import (
    Layout,
    apply_layout,
    check_layout,
    layout_poses,
    layout_targets,
    sample_layouts,
)
from drake_teleop.tasks.valve.episodes.transport.mapping import (
    MappedHandTargetTrajectory,
    fit_transport,
    map_samples,
)
from drake_teleop.tasks.valve.episodes.transport.rigid import gripper_events, rigid_path
from drake_teleop.tasks.valve.episodes.transport.run import TransportOptions, check_transport_out
from drake_teleop.tasks.valve.episodes.transport.source import (
    SourceEpisode,
    TransportError,
    check_valve_episode,
)
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import SceneError
from drake_teleop.tasks.valve.trials import TrialParams


def _path(scene, n=60, fps=10.0):
    """A synthetic hand path: from above valve 0's grasp down onto it, closing, turning
    90 degrees about the valve axis, opening and retreating; ``(t, poses, widths)``."""
    X_G = layout_targets(scene, "direct")[0]
    t = np.arange(n) / fps
    poses, widths = [], []
    for k in range(n):
        s = k / (n - 1)
        lift = 0.1 * max(0.0, 1 - 3 * s) + 0.1 * max(0.0, 3 * s - 2)
        turn = np.pi / 2 * min(1.0, max(0.0, 3 * s - 1))
        X = X_G.multiply(RigidTransform(RollPitchYaw(0, 0, turn), [0, 0, -lift]))
        poses.append(np.concatenate([X.translation(), X.rotation().ToQuaternion().wxyz()]))
        widths.append(0.0 if 0.3 <= s <= 0.7 else 0.08)
    return t, np.array(poses), np.array(widths)


def _sample(traj, times):
    out, buf = [], np.zeros(14)
    for s in times:
        traj.target(float(s), buf)
        out.append(buf.copy())
    return np.array(out)


def test_the_mapped_path_at_the_source_layout_is_the_recorded_path():
    """Fitted from the source layout to itself, the mapping leaves the recorded hand
    target (pose, twist, gripper) as it is at every time."""
    scene = valve_scene.load_scene("default")
    P = layout_poses(scene, "direct")
    mapping = fit_transport("iterative", P, P)
    t, poses, widths = _path(scene)
    recorded = HandTargetTrajectory(t, poses, widths)
    times = np.linspace(0, t[-1], 137)
    a = _sample(recorded, times)
    b = _sample(MappedHandTargetTrajectory(recorded, mapping), times)
    np.testing.assert_allclose(b, a, atol=1e-9)
    np.testing.assert_allclose(map_samples(mapping, poses), poses, atol=1e-9)


def test_a_moved_block_moves_the_mapped_path_with_it():
    """The block moved by 6 cm and turned 15 degrees: the mapped path meets the new grasp
    (to the fit's 1 mm), and its velocity is the mapped one (J v), not the recorded one."""
    scene = valve_scene.load_scene("default")
    b = scene.remote.block
    new = apply_layout(scene, Layout([b.xyz[0] + 0.06, b.xyz[1] - 0.03, b.xyz[2]],
                                     b.rpy_deg[2] + 15.0))  # fmt: skip
    mapping = fit_transport("iterative", layout_poses(scene, "direct"), layout_poses(new, "direct"))
    t, poses, widths = _path(scene)
    recorded = HandTargetTrajectory(t, poses, widths)
    mapped = MappedHandTargetTrajectory(recorded, mapping)
    k = 30  # closed on the handle
    at = _sample(mapped, [t[k]])[0]
    G_new = layout_targets(new, "direct")[0]
    src_at = _sample(recorded, [t[k]])[0]
    # The recorded pose relative to the source grasp equals the mapped one relative to the
    # new grasp.
    G_src = layout_targets(scene, "direct")[0]
    p_rel_src = G_src.inverse().multiply(src_at[:3])
    p_rel_new = G_new.inverse().multiply(at[:3])
    assert np.linalg.norm(p_rel_new - p_rel_src) < 3e-3
    assert np.linalg.norm(at[:3] - src_at[:3]) > 0.03  # it did move
    # Velocities through J: the mapped twist is the mapping's, on a moving part of the path.
    k = 5
    rec = _sample(recorded, [t[k]])[0]
    out = _sample(mapped, [t[k]])[0]
    v2, w2 = mapping.forward_velocity(rec[:3], rec[3:7], rec[10:13], rec[7:10])
    np.testing.assert_allclose(out[10:13], v2, atol=1e-12)
    np.testing.assert_allclose(out[7:10], w2, atol=1e-12)
    assert np.linalg.norm(rec[10:13]) > 0.01 and not np.allclose(out[10:13], rec[10:13])
    np.testing.assert_array_equal(out[13], rec[13])


def test_gripper_events_are_the_closings_and_openings():
    w = np.array([0.08, 0.08, 0.0, 0.0, 0.08, 0.08, 0.01, 0.08])
    assert gripper_events(w) == [(2, "grasp"), (4, "release"), (6, "grasp"), (7, "release")]
    assert gripper_events(np.full(5, 0.08)) == []


def test_the_rigid_baseline_moves_each_segment_with_its_valve():
    scene = valve_scene.load_scene("default")
    t, poses, widths = _path(scene)
    src = layout_targets(scene, "direct")
    # The identity, no interpolation: the recorded path itself, cut in three segments.
    same = rigid_path(t, poses, widths, src, src, interp_s=0.0, fps=10.0)
    np.testing.assert_allclose(same["poses"], poses, atol=1e-12)
    np.testing.assert_array_equal(same["t"], t)
    assert [s[2] for s in same["segments"]] == [0, 0, 0] and len(same["segments"]) == 3
    # Valve 0 moved: every sample moves with it; 0.3 s of interpolation at 10 fps inserts
    # 3 samples at each of the 2 seams, the gripper held there.
    X = RigidTransform(RollPitchYaw(0, 0, 0.2), [0.05, -0.02, 0.0])
    new = [X.multiply(G) for G in src]
    moved = rigid_path(t, poses, widths, src, new, interp_s=0.3, fps=10.0)
    assert moved["inserted_s"] == pytest.approx(0.6)
    assert len(moved["t"]) == len(t) + 6 and np.all(np.diff(moved["t"]) > 0)
    np.testing.assert_allclose(moved["t"][-1], t[-1] + 0.6)
    p0 = X.multiply(poses[0, :3])
    np.testing.assert_allclose(moved["poses"][0, :3], p0, atol=1e-12)
    np.testing.assert_allclose(moved["poses"][-1, :3], X.multiply(poses[-1, :3]), atol=1e-12)
    assert np.array_equal(np.unique(moved["widths"]), np.unique(widths))
    # No grasp: nothing to cut at.
    with pytest.raises(TransportError, match="no grasp event"):
        rigid_path(t, poses, np.full(len(t), 0.08), src, new)


def test_a_segment_after_a_release_goes_with_the_next_grasp():
    scene = valve_scene.load_scene("default")
    src = layout_targets(scene, "direct")
    t = np.arange(8) / 10.0
    at = [0, 0, 0, 0, 1, 1, 1, 1]  # near valve 0, then near valve 1
    poses = np.array([np.concatenate([src[v].translation(), [1, 0, 0, 0]]) for v in at])
    widths = np.array([0.08, 0.0, 0.0, 0.08, 0.08, 0.0, 0.08, 0.08])
    path = rigid_path(t, poses, widths, src, src, interp_s=0.0, fps=10.0)
    assert path["segments"] == [[0, 1, 0], [1, 3, 0], [3, 5, 1], [5, 6, 1], [6, 8, 1]]


def _source(scene):
    robots = {side: load_robot("panda") for side in ("local", "remote")}
    z = np.zeros(2)
    return SourceEpisode(
        root=None, episode=0, metadata={}, config=None, scene=scene, nominal=scene,
        robots=robots, trial=TrialParams(), method="direct", t=z, poses=z, widths=z,
        t_done=0.0, fps=10,
    )  # fmt: skip


def test_layouts_are_seeded_reachable_and_move_the_valves_when_asked():
    scene = valve_scene.load_scene("default")
    src = _source(scene)
    a = sample_layouts(src, 3, seed=4)
    assert a == sample_layouts(src, 3, seed=4) and a != sample_layouts(src, 3, seed=5)
    b0 = scene.remote.block
    for lay in a:
        assert abs(lay.xyz[0] - b0.xyz[0]) <= 0.08 and abs(lay.yaw_deg - b0.rpy_deg[2]) <= 25
        assert lay.xyz[2] == b0.xyz[2] and lay.valve_offsets == []
        check_scene(apply_layout(scene, lay), src.robots)
    # Per-valve moves: within their bounds, and each valve's grasp moves by its own.
    c = sample_layouts(src, 3, seed=4, valve_jitter_m=0.02, handle_jitter_deg=10.0)
    for lay in c:
        off = np.array(lay.valve_offsets)
        assert off.shape == (4, 3) and np.abs(off[:, :2]).max() <= 0.02
        assert np.abs(off[:, 2]).max() <= 10.0 and np.abs(off).min() > 0
        check_scene(apply_layout(scene, lay), src.robots)
    lay = c[0]
    rigid = Layout(lay.xyz, lay.yaw_deg)
    g_rigid = layout_targets(apply_layout(scene, rigid), "direct")
    g_moved = layout_targets(apply_layout(scene, lay), "direct")
    shifts = [
        np.linalg.norm(a.translation() - b.translation())
        for a, b in zip(g_rigid, g_moved, strict=True)
    ]
    expected = np.linalg.norm(np.array(lay.valve_offsets)[:, :2], axis=1)
    np.testing.assert_allclose(shifts, expected, atol=1e-9)
    # An unreachable layout fails the checks.
    with pytest.raises(SceneError, match="workspace"):
        check_layout(src, Layout([1.5, 0.0, b0.xyz[2]], 0.0))


def test_episodes_that_are_not_valve_episodes_are_refused_in_one_line():
    with pytest.raises(TransportError, match="interactive session"):
        check_valve_episode({"source": "interactive"}, 0)
    with pytest.raises(TransportError, match="no scene_yaml.*valve task only"):
        check_valve_episode({"experiment_yaml": "", "robots_yaml": {}, "trial": {},
                             "metrics": {}}, 3)  # fmt: skip
    pick = "name: pick_place\nobjects:\n  - {name: block}\n"
    with pytest.raises(TransportError, match="not a valve scene"):
        check_valve_episode({"experiment_yaml": "", "scene_yaml": pick, "robots_yaml": {},
                             "trial": {}, "metrics": {}}, 1)  # fmt: skip


def test_bad_command_lines_are_one_line(tmp_path, capsys):
    assert cli.main(["transport", str(tmp_path / "none"), "--layouts", "2"]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert cli.main(["transport", str(tmp_path), "--layouts", "0"]) == 2
    assert "nothing to transport" in capsys.readouterr().err
    assert cli.main(["transport", str(tmp_path), "--layouts", "1", "--layout", "1,2"]) == 2
    err = capsys.readouterr().err
    assert "X,Y,Z,YAW_DEG" in err and len(err.strip().splitlines()) == 1


def test_an_out_folder_resumes_only_a_transport_of_the_same_options(tmp_path):
    """A folder's transport is resumed by one of the same dataset and sampler options,
    whatever the layouts, methods and episodes asked for; anything else is one line
    unless --force, which deletes nothing by itself."""
    root, out = tmp_path / "ds", tmp_path / "out"
    root.mkdir()
    assert check_transport_out(out, root, TransportOptions()) is None  # new
    out.mkdir()
    assert check_transport_out(out, root, TransportOptions()) is None  # empty
    saved = {"dataset": str(root), "options": dataclasses.asdict(TransportOptions(seed=3)),
             "entries": {}, "sources": []}  # fmt: skip
    (out / "summary.json").write_text(json.dumps(saved))
    more = TransportOptions(
        seed=3, layouts=20, methods=["nn"], baselines=["rigid"], episodes=[0, 1],
        extra_layouts=[Layout([0.5, 0, 0.2], 0.0)],
    )  # fmt: skip
    assert check_transport_out(out, root, more) == saved
    for opts, flag in [
        (TransportOptions(seed=4), "--seed 3 (this command: 4)"),
        (TransportOptions(seed=3, xy_range_m=0.1), "--xy-range 0.08 (this command: 0.1)"),
        (TransportOptions(seed=3, yaw_range_deg=5.0), "--yaw-range-deg"),
        (TransportOptions(seed=3, valve_jitter_m=0.01), "--valve-jitter"),
        (TransportOptions(seed=3, handle_jitter_deg=1.0), "--handle-jitter-deg"),
        (TransportOptions(seed=3, interp_s=0.5), "--interp-s"),
    ]:
        with pytest.raises(TransportError, match="--force") as e:
            check_transport_out(out, root, opts)
        assert flag in str(e.value) and "\n" not in str(e.value)
        assert check_transport_out(out, root, opts, force=True) is None
    with pytest.raises(TransportError, match="another dataset"):
        check_transport_out(out, tmp_path / "other", TransportOptions(seed=3))
    assert json.loads((out / "summary.json").read_text()) == saved  # nothing was deleted
    (out / "summary.json").write_text("{")
    with pytest.raises(TransportError, match="summary.json cannot be read"):
        check_transport_out(out, root, TransportOptions(seed=3))
    (out / "summary.json").unlink()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(TransportError, match="holds no transport"):
        check_transport_out(out, root, TransportOptions())
    with pytest.raises(TransportError, match="holds notes.txt"):
        check_transport_out(out, root, TransportOptions(), force=True)


# --- a recorded episode, transported ----------------------------------------------------


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("transport")
    argv = ["valve", "--method", "direct", "--trials", "1", "--valves", "1", "--record"]
    assert cli.main([*argv, "--no-plots", "--out", str(tmp / "rec")]) == 0
    return tmp


@pytest.mark.slow
def test_a_recorded_episode_transports_to_new_layouts(recorded, capsys):
    """Two sampled layouts and one out of reach, iterative and rigid: the reachable ones
    turn the valve with both, the unreachable one is a recorded failure, and the
    transported dataset loads with LeRobot, each episode naming its source and layout."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, out = recorded / "rec" / "dataset", recorded / "out"
    argv = ["transport", str(root), "--layouts", "2", "--method", "iterative"]
    argv += ["--baseline", "rigid", "--out", str(out), "--layout", "1.5,0,0.17,0"]
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    assert "iterative: 2/3 layouts succeeded" in text and "rigid: 2/3" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is True
    for name in ("iterative", "rigid"):
        e = summary["entries"][name]
        assert e["layouts_tried"] == 3 and e["success_rate"] == pytest.approx(2 / 3)
        assert e["failures_by_cause"] == {"unreachable": 1}
        assert e["runs"][2]["cause"] == "unreachable" and "workspace" in e["runs"][2]["error"]
        assert 0 < e["max_ee_accel"] < 50
    layouts = [r["layout"] for r in summary["entries"]["rigid"]["runs"][:2]]
    assert layouts[0] != layouts[1] and layouts[0] != summary["sources"][0]["layout"]
    ds = LeRobotDataset(REPO_ID, root=out / "dataset", video_backend="pyav")
    assert ds.meta.total_episodes == 4
    meta = read_episode_metadata(out / "dataset")
    assert [m["transport"]["method"] for m in meta] == ["iterative", "rigid"] * 2
    for m in meta:
        tr = m["transport"]
        assert tr["source"] == {"dataset": str(root), "episode": 0}
        assert tr["failed"] is False and m["success"] is True
        assert m["scene_yaml"] and m["experiment_yaml"]  # replayable
    iterative = meta[0]["transport"]
    assert iterative["fit"]["converged"]
    mapping = load_mapping(out / "dataset" / iterative["mapping_file"])
    assert mapping.kind == "iterative"
    # The last frame's valve angle (the dataset's own numbers) is past the threshold.
    last = ds[int(ds.meta.episodes[0]["dataset_to_index"]) - 1]
    names = list(ds.features["observation.environment_state"]["names"])
    angle = float(last["observation.environment_state"][names.index("remote_valve0.angle")])
    assert np.rad2deg(angle) >= 85
    # The same command again finds every run done and runs none; another seed into the
    # same folder is refused, the folder unchanged.
    before = (out / "summary.json").read_text()
    assert cli.main(argv) == 0
    assert "6 runs planned, 6 already in" in capsys.readouterr().out
    assert ds.meta.total_episodes == 4 == len(read_episode_metadata(out / "dataset"))
    assert cli.main([*argv, "--seed", "1"]) == 2
    err = capsys.readouterr().err
    assert "--seed 0 (this command: 1)" in err and "--force" in err
    assert (
        json.loads(before)["entries"] == json.loads((out / "summary.json").read_text())["entries"]
    )


#: Entry and metadata fields that time the run (they differ between any two runs).
_TIMES = ("wall_s", "fit_wall_s", "wall_time_s", "train_time_s", "cpu_time_s",
          "cpu_real_time_factor", "real_time_factor", "mapping_eval_ms")  # fmt: skip


def _untimed(x):
    if isinstance(x, dict):
        return {k: _untimed(v) for k, v in x.items() if k not in _TIMES}
    if isinstance(x, list):
        return [_untimed(v) for v in x]
    return x


def _frames(root):
    import pandas as pd

    files = sorted((root / "data").rglob("*.parquet"))
    frame = pd.concat([pd.read_parquet(f) for f in files]).reset_index(drop=True)
    return {c: np.stack(frame[c].to_numpy()) for c in frame.columns}


@pytest.mark.slow
def test_runs_resume_into_the_same_out_and_fan_out_to_dask_workers_alike(recorded, capsys):
    """One layout, then two into the same --out: the second command runs only the new
    layout and appends its episode. Two layouts on two Dask workers into another folder
    give the same summary entries, to the bit (times aside), and the same episodes."""
    root, a, b = recorded / "rec" / "dataset", recorded / "serial", recorded / "workers"
    argv = ["transport", str(root), "--method", "iterative", "--no-progress"]
    assert cli.main([*argv, "--layouts", "1", "--out", str(a)]) == 0
    assert "1 runs planned, 0 already in" in capsys.readouterr().out
    first = json.loads((a / "summary.json").read_text())["entries"]["iterative"]["runs"]
    assert cli.main([*argv, "--layouts", "2", "--out", str(a)]) == 0
    assert "2 runs planned, 1 already in" in capsys.readouterr().out
    serial = json.loads((a / "summary.json").read_text())
    assert serial["complete"] is True and serial["this_command"]["ran"] == 1
    runs = serial["entries"]["iterative"]["runs"]
    assert [r["layout_index"] for r in runs] == [0, 1] and runs[0] == first[0]  # not rerun
    assert serial["entries"]["iterative"]["layouts_tried"] == 2
    meta = read_episode_metadata(a / "dataset")
    assert [m["transport"]["layout_index"] for m in meta] == [0, 1]
    assert [r["dataset_episode"] for r in runs] == [0, 1]
    assert cli.main([*argv, "--layouts", "2", "--workers", "2", "--out", str(b)]) == 0
    assert "2 run now" in capsys.readouterr().out
    fanned = json.loads((b / "summary.json").read_text())
    assert fanned["machine"]["process_layout"] == "Dask workers (2)"
    assert fanned["this_command"]["workers"] == 2
    assert _untimed(fanned["entries"]) == _untimed(serial["entries"])
    assert _untimed(read_episode_metadata(b / "dataset")) == _untimed(meta)
    fa, fb = _frames(a / "dataset"), _frames(b / "dataset")
    assert fa.keys() == fb.keys() and len(fa["index"]) > 100
    for k in fa:
        np.testing.assert_array_equal(fa[k], fb[k], err_msg=k)


@pytest.mark.slow
def test_a_signal_keeps_the_finished_runs_and_the_same_command_resumes(recorded, capsys):
    """SIGTERM during the second of two runs: exit 130, the first run's entry and episode
    kept (complete: false, the dataset loads); the same command then runs the second."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, out = recorded / "rec" / "dataset", recorded / "stopped"
    args = ["transport", str(root), "--layouts", "2", "--method", "iterative", "--out", str(out)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "drake_teleop.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    t0 = time.monotonic()
    while not (out / "summary.json").exists():  # written after the first run
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 300, "no summary.json after 300 s"
        time.sleep(0.2)
    time.sleep(2.0)  # inside the second run's simulation
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "SIGTERM: stopping" in err and "the same command resumes" in err
    assert "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False
    assert [r["layout_index"] for r in summary["entries"]["iterative"]["runs"]] == [0]
    ds = LeRobotDataset(REPO_ID, root=out / "dataset", video_backend="pyav")
    assert ds.meta.total_episodes == 1
    assert cli.main([*args, "--no-progress"]) == 0
    assert "2 runs planned, 1 already in" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is True
    assert [r["layout_index"] for r in summary["entries"]["iterative"]["runs"]] == [0, 1]
    meta = read_episode_metadata(out / "dataset")
    assert [m["transport"]["layout_index"] for m in meta] == [0, 1]


@pytest.mark.slow
def test_an_address_no_scheduler_answers_at_is_one_line_and_writes_nothing(
    recorded, capsys, tmp_path
):
    import dask

    root, out = recorded / "rec" / "dataset", tmp_path / "o"
    argv = ["transport", str(root), "--layouts", "1", "--out", str(out)]
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert cli.main([*argv, "--address", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "--address tcp://127.0.0.1:9: cannot reach the Dask scheduler" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


@pytest.mark.slow
def test_a_dataset_of_another_task_is_refused_in_one_line(recorded, capsys, tmp_path):
    root = tmp_path / "other"
    shutil.copytree(recorded / "rec" / "dataset", root)
    lines = (root / EPISODES_FILE).read_text().splitlines()
    m = json.loads(lines[0])
    m["scene_yaml"] = "name: pick_place\nobjects: []\n"
    (root / EPISODES_FILE).write_text(json.dumps(m) + "\n")
    assert cli.main(["transport", str(root), "--layouts", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "not a valve scene" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "summary.json").exists()


@pytest.mark.slow
def test_the_nn_transport_is_a_flow_fitted_with_the_runs_settings():
    """A few training steps only (the config's fit.nn, as the valve runner reads it): the
    mapping is a flow that maps the path to finite poses near the new grasps."""
    from drake_teleop.tasks.valve.experiment_config import ValveExperimentConfig

    scene = valve_scene.load_scene("default")
    b = scene.remote.block
    new = apply_layout(scene, Layout([b.xyz[0] + 0.04, b.xyz[1], b.xyz[2]], b.rpy_deg[2]))
    config = ValveExperimentConfig()
    config.fit.nn.max_steps = 30
    mapping = fit_transport("nn", layout_poses(scene, "direct"), layout_poses(new, "direct"),
                            config)  # fmt: skip
    assert mapping.kind == "flow"
    t, poses, widths = _path(scene)
    out = _sample(MappedHandTargetTrajectory(HandTargetTrajectory(t, poses, widths), mapping),
                  t[::10])  # fmt: skip
    assert np.isfinite(out).all()
    np.testing.assert_allclose(np.linalg.norm(out[:, 3:7], axis=1), 1.0, atol=1e-9)
