"""``drake-teleop run TASK``: bad input refused in one line before any work, the trials a
pick-and-place run draws, its summary, and a valve task's run equal to ``drake-teleop valve``'s."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from drake_teleop.cli.main import main
from drake_teleop.tasks.pick.trials import (
    TaskTrialParams,
    perturb_task,
    sample_task_trials,
)
from drake_teleop.tasks.schema import TASK_DIR, load_task
from drake_teleop.tasks.schema.geometry import object_transforms

ROOT = Path(__file__).resolve().parents[1]


def _valve_task_turned_80(tmp_path: Path) -> str:
    """The valve task with one success threshold changed: neither runner takes it."""
    text = (TASK_DIR / "valve.yaml").read_text()
    assert "at_least_deg: 85.0" in text
    path = tmp_path / "valve80.yaml"
    path.write_text(text.replace("at_least_deg: 85.0", "at_least_deg: 80.0", 1))
    return str(path)


def _a_file(tmp_path: Path) -> str:
    (tmp_path / "file").write_text("x")
    return str(tmp_path / "file")


def _non_empty(tmp_path: Path) -> str:
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    return str(tmp_path / "full")


BAD = [
    (lambda t: ["nosuch"], "unknown task 'nosuch'; shipped tasks:"),
    (lambda t: [str(t / "missing.yaml")], "missing.yaml"),
    (lambda t: ["pick_place", "--valves", "1"], "--valves: 'pick_place' is a pick-and-place task"),
    (
        lambda t: ["peg_in_hole", "--operator", "camera", "--delay-ms", "5"],
        "--operator, --delay-ms: 'peg_in_hole' is a pick-and-place task",
    ),
    (lambda t: ["pick_place", "--scene", "default"], "--scene: drake-teleop run takes the task"),
    (lambda t: ["valve", "--from-manifest", "m.json"], "--from-manifest: a run's manifest"),
    (lambda t: ["pick_place", "--trials", "0"], "argument --trials: must be >= 1"),
    (lambda t: ["pick_place", "--method", "all3"], "argument --method: invalid choice"),
    (lambda t: ["pick_place", "--out", _a_file(t)], "exists and is not a folder"),
    (lambda t: ["pick_place", "--out", _non_empty(t)], "exists and is not empty"),
    (
        lambda t: ["pick_place", "--trials", "100000"],
        "past the limit of 1,000,000 simulated s",
    ),
    (
        lambda t: [_valve_task_turned_80(t)],
        "does not judge turned valves (a valve task runs through the valve runner); nor does "
        "the valve runner take it (success[0]: the valve runner counts",
    ),
    # A valve task: the valve command's own checks.
    (lambda t: ["valve", "--valves", "9"], "--valves"),
]


@pytest.mark.parametrize("argv, fragment", BAD, ids=[f"row{i}" for i in range(len(BAD))])
def test_bad_input_is_one_line_and_exit_2_before_any_work(tmp_path, capsys, argv, fragment):
    out = tmp_path / "run_out"
    args = argv(tmp_path)
    if "--out" not in args:
        args += ["--out", str(out)]
    capsys.readouterr()
    assert main(["run", *args]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.count("\n") == 0 and fragment in err, err
    assert "Traceback" not in captured.err
    assert not out.exists()  # nothing written


def test_trial_zero_is_the_task_as_written_and_trial_k_does_not_depend_on_n():
    a, b = sample_task_trials(3, seed=5), sample_task_trials(8, seed=5)
    assert a == b[:3]
    assert a[0] == TaskTrialParams(seed=5)
    assert a[1] != a[2] and sample_task_trials(3, seed=6)[1] != a[1]
    for t in b[1:]:
        assert 0.8 <= t.operator_stiffness_scale <= 1.25
        assert 0.8 <= t.operator_speed_scale <= 1.2
        assert t.position_noise_m == 0.004 and t.angle_noise_deg == 3.0


def _moved(task, trial, side):
    before = object_transforms(task, side)
    after = object_transforms(perturb_task(task, trial), side)
    return before, after


@pytest.mark.parametrize("side", ["local", "remote"])
def test_a_trial_moves_what_stands_on_the_table_in_its_plane(side):
    task = load_task("peg_in_hole")
    trial = sample_task_trials(2, seed=0)[1]
    before, after = _moved(task, trial, side)
    assert task == load_task("peg_in_hole")  # the task itself is unchanged
    for name in ("fixture", "peg"):
        d = before[name].inverse().multiply(after[name])
        shift = np.linalg.norm(d.translation())
        assert 1e-5 < shift < 0.03, (name, shift)
        z = after[name].translation()[2] - before[name].translation()[2]
        assert abs(z) < 1e-12, name  # still standing on the table
        R_z = after[name].rotation().matrix()[:, 2]
        assert np.allclose(R_z, before[name].rotation().matrix()[:, 2], atol=1e-12)  # yaw only
    assert before["table"].IsExactlyEqualTo(after["table"])
    # The fixture's walls ride on it: the hole keeps its shape.
    for wall in ("wall_left", "wall_right", "wall_front", "wall_back"):
        X_a = before["fixture"].inverse().multiply(before[wall])
        X_b = after["fixture"].inverse().multiply(after[wall])
        assert X_a.IsNearlyEqualTo(X_b, 1e-12), wall


def test_the_nominal_trial_changes_nothing():
    task = load_task("pick_place")
    for side in ("local", "remote"):
        before, after = _moved(task, TaskTrialParams(seed=3), side)
        assert all(before[n].IsExactlyEqualTo(after[n]) for n in before)


SUMMARY_KEYS = ("success_rate", "duration_s", "interaction_force_n", "placement_error_m")


@pytest.mark.slow
def test_a_pick_place_run_writes_the_summary_and_the_manifest(tmp_path, capsys):
    """One nominal iterative trial (2 to 4 min on the 2-core development machine)."""
    out = tmp_path / "pp"
    assert (
        main(["run", "pick_place", "--method", "iterative", "--trials", "1", "--out", str(out)])
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    entry = summary["methods"]["iterative"]
    assert set(SUMMARY_KEYS) <= set(entry)
    assert list(summary["methods"]) == ["iterative"] and entry["trials"] == 1
    assert entry["success_rate"] == 1.0, entry["failed_checks"]
    assert 30.0 < entry["duration_s"]["mean"] < 45.0
    assert 0.0 < entry["placement_error_m"]["mean"] < 0.01
    assert entry["placement_error_deg"]["max"] < 10.0
    assert entry["interaction_force_n"]["mean"] > 0.0
    assert summary["trials"][0]["status"] == "ok" and summary["complete"] is True
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["command"] == "run" and manifest["status"] == "complete"
    assert manifest["config"]["trials"] == [vars(TaskTrialParams(seed=0))]
    printed = capsys.readouterr().out
    assert "iterative   1/1 (100 %)" in printed and "remote placement error" in printed


@pytest.mark.slow
def test_a_valve_task_runs_as_the_valve_command_to_the_bit(tmp_path, capsys):
    """``run valve`` and ``valve --scene valve`` with the same options: every logged
    array equal (scripts/compare_runs.py), and the summary keys of every task."""
    options = ["--method", "direct", "--trials", "1", "--valves", "1", "--no-plots"]
    options += ["--parallel-sides", "off"]
    a, b = tmp_path / "run", tmp_path / "valve"
    assert main(["run", "valve", *options, "--out", str(a)]) == 0
    assert main(["valve", "--scene", "valve", *options, "--out", str(b)]) == 0
    capsys.readouterr()
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import compare_runs
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    assert compare_runs.main([str(a), str(b)]) == 0
    printed = capsys.readouterr().out
    assert "max |difference| = 0\n" in printed, printed
    entry = json.loads((a / "summary.json").read_text())["methods"]["direct"]
    for key in ("success_rate", "duration_s", "interaction_force_n", "remote_valve_angles_deg"):
        assert key in entry
    assert entry["success_rate"] == 1.0 and entry["remote_valve_angles_deg"][0][0] > 85.0


@pytest.mark.slow
def test_sigint_stops_a_pick_place_run_and_keeps_the_summary(tmp_path):
    out = tmp_path / "pp"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "drake_teleop.cli", "run", "pick_place", "--method", "direct",
         "--trials", "2", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    t0 = time.monotonic()
    while not (out / "manifest.json").exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 300, "no manifest"
        time.sleep(0.2)
    time.sleep(15.0)  # into the first trial's simulation
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "SIGINT: stopping" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False
    assert [t["status"] for t in summary["trials"]] == ["interrupted", "not_run"]
    assert summary["trials"][0]["partial_metrics"]["complete"] is False
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"
