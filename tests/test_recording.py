"""Runs recorded as LeRobot datasets, checked by loading them back with LeRobot's own
``LeRobotDataset`` (local folder, no network).

The fast tests write synthetic frames through the recording's writer; the slow ones record
real valve trials through the command line and compare the dataset with the Drake logs.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed

from drake_teleop.cli import main as cli
from drake_teleop.cli.dataset import format_summary
from drake_teleop.common.manifest import MANIFEST_FORMAT
from drake_teleop.recording.dataset import (
    EPISODES_FILE,
    REPO_ID,
    dataset_summary,
    read_episode_metadata,
)
from drake_teleop.recording.features import ACTION, STATE, image_key, make_layout
from drake_teleop.recording.recording_config import RecordConfig, check_record_config
from drake_teleop.recording.session import Recording
from drake_teleop.robots import load_robot
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve.episodes.record import expected_features
from drake_teleop.tasks.valve.experiment_config import (
    SceneChoiceConfig,
    ValveExperimentConfig,
    dump_config,
)
from drake_teleop.tasks.valve.trials import TrialParams, sample_trials

_SIZES = {"local_arm_state": 4, "remote_arm_state": 4, "gripper_command": 1}
_JOINTS = {"local": ["a", "b"], "remote": ["c", "d"]}


def _load(root):
    """The dataset as LeRobot's own class loads it (lerobot: the test extra installs it;
    imported here so that an environment without it fails these tests, not the
    collection of the others)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(REPO_ID, root=root, video_backend="pyav")


def _recording(root, cameras=(), rate_hz=10.0, shape=(48, 64, 3)):
    layout = make_layout(_SIZES, joint_names=_JOINTS, cameras=cameras, image_shape=shape)
    config = RecordConfig(enabled=True, rate_hz=rate_hz)
    rec = Recording(config, root, option="--record-to", robot_type="a/b")

    class _Extension:  # what the recorder's extension gives the recording
        pass

    ext = _Extension()
    ext.layout = layout
    rec._extension = ext
    return rec, layout


def _frames(rec, n, start, rate_hz=10.0, cameras=(), shape=(48, 64, 3)):
    """``n`` frames: state k + start (each element), images a moving bright square."""
    rec._task = "test task"
    for k in range(n):
        frame = {
            STATE: np.full(8, k + start, np.float32),
            ACTION: np.array([0.01 * (k + start)], np.float32),
        }
        for camera in cameras:
            image = np.full(shape, 40, np.uint8)
            x = 4 * k % (shape[1] - 16)
            image[8:24, x : x + 16] = 230
            frame[image_key(camera)] = image
        rec._add(k / rate_hz, frame)


def test_record_config_problems_name_the_field():
    assert check_record_config(RecordConfig()) == []
    bad = RecordConfig(cameras="front", rate_hz=29.5, width=8, fov_y_deg=0.0)
    fields = [name for name, _ in check_record_config(bad)]
    assert fields == ["cameras", "rate_hz", "width", "fov_y_deg"]


def test_episodes_round_trip_through_lerobot(tmp_path):
    """Saved episodes load back with their frames, simulated-time stamps and metadata; a
    discarded one leaves no trace; appending with the same features adds episodes."""
    root = tmp_path / "ds"
    rec, layout = _recording(root, cameras=("remote_scene",))
    _frames(rec, 12, 0, cameras=("remote_scene",))
    assert rec.end({"method": "direct", "success": True}, keep=True) == 0
    _frames(rec, 5, 100, cameras=("remote_scene",))
    assert rec.end({"method": "direct", "success": False}, keep=False) is None
    _frames(rec, 7, 50, cameras=("remote_scene",))
    assert rec.end({"method": "nn", "success": False}, keep=True) == 1
    rec.close()
    # Appending: a new recording of the same features into the same folder.
    rec2, _ = _recording(root, cameras=("remote_scene",))
    _frames(rec2, 3, 200, cameras=("remote_scene",))
    assert rec2.end({"method": "iterative", "success": True}, keep=True) == 2
    rec2.close()

    ds = _load(root)
    assert ds.meta.total_episodes == 3 and len(ds) == 12 + 7 + 3 and ds.fps == 10
    assert ds.features[STATE]["names"] == layout.names[STATE]
    lengths = [int(ds.meta.episodes[k]["length"]) for k in range(3)]
    assert lengths == [12, 7, 3]
    first = ds[0]
    assert float(first["timestamp"]) == 0.0
    last = ds[11]
    assert float(last["timestamp"]) == pytest.approx(1.1, abs=1e-6)
    np.testing.assert_array_equal(last[STATE].numpy(), np.full(8, 11, np.float32))
    # The discarded episode's frames (100..104) are nowhere; the second is 50..56.
    states = [float(ds[i][STATE][0]) for i in range(len(ds))]
    assert states == [*range(12), *range(50, 57), *range(200, 203)]
    # The video: the bright square where it was drawn (lossy codec: not to the bit).
    image = ds[5][image_key("remote_scene")].numpy().transpose(1, 2, 0)
    assert image.shape == (48, 64, 3)
    assert image[8:24, 20:36].mean() > 0.75 and image[30:, :].mean() < 0.3
    meta = read_episode_metadata(root)
    assert [m["method"] for m in meta] == ["direct", "nn", "iterative"]
    assert [m["episode_index"] for m in meta] == [0, 1, 2]
    summary = dataset_summary(root)
    assert [e["success"] for e in summary["episodes"]] == [True, False, True]
    text = format_summary(summary)
    assert "3 episode(s), 22 frames at 10 fps" in text and "observation.images.remote_scene" in text


def test_a_run_that_raises_leaves_every_saved_episode(tmp_path):
    """An exception mid-episode (the trial raised, or Ctrl-C): close() drops the frames
    under way and finalizes the dataset, which loads with the saved episodes."""
    root = tmp_path / "ds"
    rec, _ = _recording(root)
    _frames(rec, 6, 0)
    rec.end({"success": True}, keep=True)
    try:
        _frames(rec, 4, 10)
        raise KeyboardInterrupt
    except KeyboardInterrupt:
        rec.discard()
    finally:
        rec.close()
    ds = _load(root)
    assert ds.meta.total_episodes == 1 and len(ds) == 6
    assert len(read_episode_metadata(root)) == 1


def test_append_with_other_features_or_rate_is_one_line(tmp_path, capsys):
    """valve --record-to an existing dataset of other features (here: no cameras vs
    scene cameras) or rate: one line, exit 2, before any fit or file."""
    config = ValveExperimentConfig(scene=SceneChoiceConfig(valves=1), methods=["direct"])
    scene = valve_scene.load_scene("default")
    robots = {side: load_robot("panda") for side in ("local", "remote")}
    root = tmp_path / "ds"
    rec = Recording(
        RecordConfig(enabled=True), root, option="--record-to", robot_type="panda/panda"
    )

    class _Extension:
        pass

    rec._extension = _Extension()
    features = expected_features(config, scene, robots)
    rec._extension.layout = type("L", (), {"features": lambda self: features})()
    rec._add(0.0, {k: np.zeros(ft["shape"], np.float32) for k, ft in features.items()})
    rec.end({"success": True}, keep=True)
    rec.close()
    before = sorted(p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file())
    capsys.readouterr()
    base = ["valve", "--method", "direct", "--trials", "1", "--valves", "1"]
    out = tmp_path / "run"
    for extra, words in (
        (["--cameras", "scene"], "feature 'observation.images.local_scene'"),
        (["--record-rate-hz", "15"], "recorded at 30 fps, this run records at 15"),
    ):
        rc = cli.main([*base, "--record-to", str(root), "--out", str(out), *extra])
        err = capsys.readouterr().err
        assert rc == 2, err
        assert len(err.strip().splitlines()) == 1 and words in err, err
        assert "append only with the same" in err
        assert not out.exists()
    after = sorted(p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file())
    assert before == after
    # A folder of something else is refused too.
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("x")
    rc = cli.main([*base, "--record-to", str(tmp_path / "other"), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "holds no LeRobot dataset" in err and not out.exists()


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--record-rate-hz", "29.5"], "record.rate_hz: must be a whole number"),
        (["--record-rate-hz", "0"], "record.rate_hz: must be in (0, 1000]"),
        (["--parallel-sides"], "not with --parallel-sides"),
    ],
)
def test_bad_record_options_are_one_line(tmp_path, capsys, extra, words):
    out = tmp_path / "run"
    argv = ["valve", "--trials", "1", "--record", "--out", str(out), *extra]
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and words in err, err
    assert not out.exists()


def test_the_valve_command_imports_lerobot_only_to_record():
    """Importing what a valve run without --record uses (the command, the experiment, the
    recording's config, features, recorder and session) imports neither lerobot nor the
    datasets library: those seconds are paid by recorded runs only."""
    code = (
        "import sys\n"
        "import drake_teleop.cli.valve, drake_teleop.cli.dataset, drake_teleop.cli.replay\n"
        "import drake_teleop.tasks.valve.experiment, drake_teleop.recording.session\n"
        "bad = sorted({m.split('.')[0] for m in sys.modules} & {'lerobot', 'datasets'})\n"
        "print(bad)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_dataset_info_of_a_folder_that_is_none_is_one_line(tmp_path, capsys):
    rc = cli.main(["dataset", "info", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and "not a LeRobot dataset" in err and len(err.strip().splitlines()) == 1


# --- real trials, recorded through the command line --------------------------------------


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A manifest rerun of two trials, the first of which cannot run (a negative friction
    scale), recorded at 15 Hz with the scene cameras."""
    tmp = tmp_path_factory.mktemp("recorded")
    scene = valve_scene.load_scene("default")
    good = sample_trials(1, seed=5)[0]
    bad = TrialParams(seed=1, valve_friction_scale=-1.0)
    config = ValveExperimentConfig(scene=SceneChoiceConfig(valves=1), methods=["direct"])
    manifest = {
        "format": MANIFEST_FORMAT,
        "command": "valve",
        "options": {},
        "config": {
            "experiment_yaml": dump_config(config),
            "scene_yaml": yaml_dump_typed(scene),
            "trials": [bad.__dict__, good.__dict__],
        },
    }
    (tmp / "hand.json").write_text(json.dumps(manifest))
    out = tmp / "run"
    argv = ["valve", "--from-manifest", str(tmp / "hand.json"), "--out", str(out), "--no-plots"]
    rc = cli.main([*argv, "--record", "--record-rate-hz", "15", "--cameras", "scene"])
    return rc, out


@pytest.mark.slow
def test_a_recorded_trial_loads_back_and_equals_the_logs(recorded, capsys):
    rc, out = recorded
    assert rc == 3  # one trial failed
    summary = json.loads((out / "summary.json").read_text())
    assert [t["status"] for t in summary["trials"]] == ["failed", "ok"]
    metrics = summary["trial_metrics"]["direct"][0]
    ds = _load(out / "dataset")
    # The failed trial is no episode; the good one is, stamped with simulated time.
    assert ds.meta.total_episodes == 1 and ds.fps == 15
    t_end = metrics["sim_time_s"] + 0.5  # the simulation runs half a second past done
    assert len(ds) == int(np.floor(t_end * 15 + 1e-9)) + 1
    t = np.array([float(ds[i]["timestamp"]) for i in range(len(ds))])
    np.testing.assert_allclose(t, np.arange(len(ds)) / 15, atol=1e-5)
    meta = read_episode_metadata(out / "dataset")
    assert len(meta) == 1 and meta[0]["trial_index"] == 1
    assert meta[0]["success"] is metrics["all_remote_turned"] is True
    assert meta[0]["trial"]["seed"] == sample_trials(1, seed=5)[0].seed
    assert (out / "dataset" / meta[0]["mapping_file"]).is_file()
    # Every third frame (t = 0.2 s * m) lies on the 0.01 s log grid: the recorded
    # vectors are the logged ones at that time, to float32.
    with np.load(out / "logs" / "direct_trial1.npz") as z:
        logs = {k: z[k] for k in z.files}
    names = {
        STATE: [
            "local_arm_state",
            "remote_arm_state",
            "local_ee_pose",
            "remote_ee_pose",
            "local_gripper_width",
            "remote_gripper_width",
            "operator_wrench",
        ],
        "observation.environment_state": [f"remote_valve{i}_state" for i in range(4)],
        ACTION: [
            "operator_hand_target",
            "gripper_command",
            "remote_reference_pose",
            "remote_reference_velocity",
        ],
    }
    checked = 0
    for i in range(0, len(ds), 3):
        frame = ds[i]
        for key, signals in names.items():
            j = int(round(t[i] / 0.01))
            assert abs(logs[f"{signals[0]}_t"][j] - t[i]) < 1e-6
            logged = np.concatenate([logs[s][j] for s in signals]).astype(np.float32)
            np.testing.assert_array_equal(frame[key].numpy(), logged, err_msg=f"{key} t={t[i]}")
        checked += 1
    assert checked > 50
    # The videos show the scene (not blank), moving between two instants.
    for camera in ("local_scene", "remote_scene"):
        a = ds[0][image_key(camera)].numpy()
        b = ds[len(ds) // 2][image_key(camera)].numpy()
        assert a.shape == (3, 240, 320) and a.std() > 0.1 and b.std() > 0.1
        assert np.abs(a - b).mean() > 0.005
    # drake-teleop dataset info prints the episode.
    assert cli.main(["dataset", "info", str(out / "dataset")]) == 0
    text = capsys.readouterr().out
    assert "1 episode(s)" in text and "direct" in text and "yes" in text


@pytest.mark.slow
def test_replay_follows_the_recording(recorded, capsys):
    """drake-teleop replay re-simulates the recorded episode from its actions alone (the
    hand target and gripper command at 15 Hz): within 1 mm RMS and 1 degree."""
    from drake_teleop.tasks.valve.episodes.replay import replay_episode

    _, out = recorded
    report = replay_episode(out / "dataset", 0)
    assert report.frames == len(_load(out / "dataset"))  # every recorded frame compared
    assert report.remote_path_rms_m < 1e-3 and report.local_path_rms_m < 1e-3
    assert report.valve_angle_error_deg["valve0"] < 1.0
    recorded_angle, replayed_angle = report.final_valve_angles_deg["valve0"]
    assert recorded_angle > 85 and abs(replayed_angle - recorded_angle) < 1.0
    assert report.recorded_success and report.replayed_success
    # The command line: the report, and a missing episode in one line.
    assert cli.main(["replay", str(out / "dataset"), "--episode", "3"]) == 2
    err = capsys.readouterr().err
    assert "--episode 3" in err and len(err.strip().splitlines()) == 1


def _start(args, tmp_path):
    env = {**os.environ, "DRAKE_TELEOP_CACHE": str(tmp_path / "cache"), "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "drake_teleop.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


@pytest.mark.slow
def test_ctrl_c_leaves_a_dataset_with_the_finished_episodes(tmp_path):
    out = tmp_path / "run"
    args = ["valve", "--method", "direct", "--trials", "3", "--valves", "1", "--no-plots"]
    proc = _start([*args, "--out", str(out), "--record"], tmp_path)
    t0 = time.monotonic()
    while not (out / "logs" / "direct_trial0.npz").exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 400
        time.sleep(0.2)
    time.sleep(5.0)  # into trial 1's simulation
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    ds = _load(out / "dataset")
    assert ds.meta.total_episodes == 1
    assert [m["trial_index"] for m in read_episode_metadata(out / "dataset")] == [0]
    assert (out / "dataset" / EPISODES_FILE).is_file()
