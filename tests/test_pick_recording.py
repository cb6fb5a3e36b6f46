"""Pick-and-place runs recorded as LeRobot datasets (``drake-teleop run TASK --record``),
loaded back with LeRobot's own ``LeRobotDataset`` and replayed from their recorded actions.

The fast tests check the features and the refusals before any work; the slow ones record a
real peg-in-hole trial (the direct mapping: no fit) through the command line and a cut one
through the library (whose Drake logs the frames are compared with).
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from drake_teleop.cli import main as cli
from drake_teleop.cli.replay import format_pick_report
from drake_teleop.recording.dataset import REPO_ID, read_episode_metadata
from drake_teleop.recording.features import ENVIRONMENT_STATE, STATE
from drake_teleop.recording.recording_config import RecordConfig
from drake_teleop.robots import load_robot
from drake_teleop.tasks.pick.record import (
    episode_metadata,
    expected_features,
    make_recording,
    trial_extension,
)
from drake_teleop.tasks.pick.trial import fit_task_mapping, simulate_task_trial
from drake_teleop.tasks.pick.trials import TaskTrialParams
from drake_teleop.tasks.schema import load_task, task_path
from drake_teleop.tasks.schema.geometry import object_transforms
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve.episodes.record import expected_features as valve_features
from drake_teleop.tasks.valve.experiment_config import ValveExperimentConfig

_POSE = ("x", "y", "z", "qw", "qx", "qy", "qz")


def _load(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(REPO_ID, root=root, video_backend="pyav")


def _columns(features: dict, key: str, prefix: str) -> list[int]:
    names = list(features[key]["names"])
    return [names.index(f"{prefix}.{p}") for p in _POSE]


def _pose(X) -> np.ndarray:
    return np.concatenate([X.translation(), X.rotation().ToQuaternion().wxyz()])


def test_a_pick_recording_holds_both_sides_object_poses():
    task = load_task("pick_place")
    features = expected_features(task, RecordConfig(enabled=True, cameras="scene"))
    names = features[ENVIRONMENT_STATE]["names"]
    # Every free object on each side, seven numbers each; the welded table and tray none.
    assert len(names) == 2 * 3 * 7
    for side in ("local", "remote"):
        for obj in ("block", "can", "slab"):
            assert f"{side}_object_{obj}_pose.qw" in names
    assert not any("table" in n or "tray" in n for n in names)
    assert "observation.images.remote_scene" in features
    assert "remote_ee_pose.x" in features[STATE]["names"]


def test_record_into_a_valve_dataset_is_one_line_before_any_work(tmp_path, capsys):
    """A dataset of other features (a valve run's: valve angles, no object poses) is
    refused before anything is fitted or written."""
    root = tmp_path / "valve_dataset"
    (root / "meta").mkdir(parents=True)
    robots = {side: load_robot("panda") for side in ("local", "remote")}
    features = valve_features(ValveExperimentConfig(), valve_scene.load_scene("default"), robots)
    (root / "meta" / "info.json").write_text(json.dumps({"features": features, "fps": 30}))
    out = tmp_path / "run"
    capsys.readouterr()
    argv = ["run", "pick_place", "--method", "direct", "--record-to", str(root)]
    assert cli.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "append only with the same features" in err, err
    assert "--record-to" in err and "Traceback" not in err
    assert not out.exists()
    assert sorted(p.name for p in root.rglob("*")) == ["info.json", "meta"]


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--cameras", "scene"], "--cameras needs --record"),
        (["--record", "--record-rate-hz", "12.5"], "--record-rate-hz must be a whole number"),
    ],
)
def test_bad_record_options_of_a_pick_run_are_one_line(tmp_path, capsys, extra, words):
    out = tmp_path / "run"
    capsys.readouterr()
    assert cli.main(["run", "peg_in_hole", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and words in err, err
    assert not out.exists()


# --- a real trial, recorded through the command line --------------------------------------


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One nominal peg-in-hole trial with the direct mapping, recorded at 10 Hz (about 25 s
    on the development machine)."""
    out = tmp_path_factory.mktemp("pick") / "run"
    argv = ["run", "peg_in_hole", "--method", "direct", "--trials", "1", "--out", str(out)]
    rc = cli.main([*argv, "--record", "--record-rate-hz", "10"])
    return rc, out


@pytest.mark.slow
def test_a_recorded_pick_trial_loads_back(recorded):
    rc, out = recorded
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    metrics = summary["trial_metrics"]["direct"][0]
    assert metrics["episode_index"] == 0
    ds = _load(out / "dataset")
    assert ds.meta.total_episodes == 1 and ds.fps == 10
    # Frames k / 10 s over the trial and the half second it settles after.
    t_end = metrics["duration_s"] + 0.5
    assert abs(len(ds) - t_end * 10) <= 1
    assert len(ds) == int(np.floor(t_end * 10 + 1e-9)) + 1
    (meta,) = read_episode_metadata(out / "dataset")
    assert meta["runner"] == "pick-and-place" and meta["task"] == "peg_in_hole"
    assert meta["method"] == "direct" and meta["mapping"]["kind"] == "direct"
    assert meta["success"] is metrics["success"] is True
    assert meta["placement_error_m"] == metrics["placement_error_m"]
    assert meta["trial"]["seed"] == 0 and meta["channel"]["delay_s"] == 0.0
    assert (out / "dataset" / meta["mapping_file"]).is_file()
    assert "name: peg_in_hole" in meta["task_yaml"]
    # The peg's recorded pose: where the task stands it at the first frame, where the
    # plant has it at the end (the pose the success checks judged) at the last.
    task = load_task(task_path("peg_in_hole"))
    rows = ds.hf_dataset.with_format("numpy")
    env = np.stack(rows[ENVIRONMENT_STATE]).astype(float)
    remote = _columns(ds.features, ENVIRONMENT_STATE, "remote_object_peg_pose")
    local = _columns(ds.features, ENVIRONMENT_STATE, "local_object_peg_pose")
    start = _pose(object_transforms(task, "remote")["peg"])
    np.testing.assert_allclose(env[0, remote[:3]], start[:3], atol=1e-3)
    final = np.array(metrics["object_poses"]["remote"]["peg"])
    np.testing.assert_allclose(env[-1, remote], final, atol=1e-5)
    assert np.linalg.norm(final[:3] - start[:3]) > 0.05  # the peg was carried
    # The direct baseline's local world has no peg: its columns hold the task's pose.
    np.testing.assert_allclose(
        env[:, local], np.tile(_pose(object_transforms(task, "local")["peg"]), (len(env), 1)),
        atol=1e-6,
    )  # fmt: skip


@pytest.mark.slow
def test_replay_of_a_pick_episode_follows_the_recording(recorded, capsys):
    """drake-teleop replay re-simulates the peg-in-hole episode from its 10 Hz hand
    targets and gripper commands: the remote path within 1 mm RMS, the peg within 1
    degree all along and placed as recorded to 1 mm and 1 degree."""
    from drake_teleop.tasks.pick.replay import open_pick_metadata, replay_pick_episode

    _, out = recorded
    root = out / "dataset"
    report = replay_pick_episode(root, 0, open_pick_metadata(root, 0))
    assert report.frames == len(_load(root))
    assert report.remote_path_rms_m < 1e-3 and report.local_path_rms_m < 1e-3
    assert report.object_angle_error_deg["peg"] < 1.0
    (rec_m, rep_m), (rec_deg, rep_deg) = report.placement_error_m, report.placement_error_deg
    assert abs(rep_m - rec_m) < 1e-3 and abs(rep_deg - rec_deg) < 1.0
    assert report.recorded_success and report.replayed_success
    text = format_pick_report(report)
    assert "placement error: recorded" in text and text.endswith("yes")
    # A missing episode: one line.
    assert cli.main(["replay", str(root), "--episode", "3"]) == 2
    err = capsys.readouterr().err
    assert "--episode 3" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_recorded_object_poses_are_the_logged_ones(tmp_path):
    """A cut trial (3 s and the settling) recorded through the library at 20 Hz: each
    frame's object poses (and end-effector poses) are the Drake logs' at its time."""
    path = task_path("peg_in_hole")
    task = load_task(path)
    record = RecordConfig(enabled=True, to=str(tmp_path / "ds"), rate_hz=20.0)
    recording = make_recording(record, task, None)
    mapping = fit_task_mapping(task, "iterative", path.parent)
    try:
        ext = trial_extension(recording, task, "iterative")
        metrics, logs = simulate_task_trial(
            task, "iterative", mapping, base=path.parent, extensions=[ext], t_max=3.0
        )
        meta = episode_metadata(task, "iterative", 0, TaskTrialParams(), metrics, record=record)
        assert recording.end(meta, keep=True, mapping=mapping) == 0
    finally:
        recording.close()
    ds = _load(tmp_path / "ds")
    assert len(ds) == int(np.floor(metrics["sim_time_s"] * 20 + 1e-9)) + 1 == 71
    rows = ds.hf_dataset.with_format("numpy")
    t = np.asarray(rows["timestamp"], float)
    env = np.stack(rows[ENVIRONMENT_STATE])
    state = np.stack(rows[STATE])
    # A frame whose event time k / 20 rounds as the logger's j / 100 does samples the same
    # instant: the logged values, to float32. Elsewhere the two times differ by a rounding
    # error that can put a plant step between them (under 1 mm of motion).
    exact = [i for i in range(len(ds)) if i * (1.0 / 20.0) == 5 * i * 0.01]
    assert len(exact) > 40
    for side in ("local", "remote"):  # the iterative method: the peg in both plants
        name = f"{side}_object_peg_pose"
        cols = _columns(ds.features, ENVIRONMENT_STATE, name)
        ee = _columns(ds.features, STATE, f"{side}_ee_pose")
        for i in range(len(ds)):
            j = 5 * i
            assert abs(logs[f"{name}_t"][j] - t[i]) < 1e-6
            if i in exact:
                np.testing.assert_array_equal(env[i, cols], logs[name][j].astype(np.float32))
                np.testing.assert_array_equal(
                    state[i, ee], logs[f"{side}_ee_pose"][j].astype(np.float32)
                )
            else:
                np.testing.assert_allclose(env[i, cols], logs[name][j], atol=1e-3)
    # The peg's columns are where the task stands it (at rest on its table in 3.5 s).
    start = _pose(object_transforms(task, "remote")["peg"])
    remote = _columns(ds.features, ENVIRONMENT_STATE, "remote_object_peg_pose")
    np.testing.assert_allclose(env[:, remote[:3]], np.tile(start[:3], (len(ds), 1)), atol=2e-3)
    # The logged peg pose is the plant's: the end pose the success checks judged.
    np.testing.assert_allclose(
        logs["remote_object_peg_pose"][-1], metrics["object_poses"]["remote"]["peg"], atol=1e-9
    )


@pytest.mark.slow
def test_sigint_keeps_the_finished_pick_episodes(tmp_path):
    """Ctrl-C in a recorded run's second trial: that trial is no episode, and the dataset
    is finalized with the first (about 40 s)."""
    out = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "drake_teleop.cli", "run", "peg_in_hole", "--method", "direct",
         "--trials", "2", "--record", "--record-rate-hz", "5", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    t0 = time.monotonic()
    for line in proc.stdout:  # the first trial's line comes once its episode is saved
        if line.startswith("direct trial 0:"):
            break
        assert time.monotonic() - t0 < 300, "no first trial"
    assert "episode 0" in line, line
    time.sleep(3.0)  # into the second trial's simulation
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert [t["status"] for t in summary["trials"]] == ["ok", "interrupted"]
    ds = _load(out / "dataset")
    assert ds.meta.total_episodes == 1
    assert [m["trial_index"] for m in read_episode_metadata(out / "dataset")] == [0]
    assert "recorded 1 episode(s)" in stdout
