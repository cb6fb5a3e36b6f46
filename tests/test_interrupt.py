"""Ctrl-C (a real SIGINT to a real ``drake-teleop`` process) loses nothing finished.

Each test starts the command with ``subprocess.Popen``, waits until it has finished
something (a trial's log, a fitted mapping, the manifest), sends SIGINT and checks what the
folder holds: exit status 130, ``"complete": false``, the finished work whole, the
partial work marked incomplete, the plots made from what exists.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from drake_teleop.mappings import load_mapping

#: Each test runs a whole command in a process of its own until it has finished something.
pytestmark = pytest.mark.slow


def _start(args, tmp_path, **env_vars):
    env = {
        **os.environ,
        "DRAKE_TELEOP_CACHE": str(tmp_path / "cache"),
        "OMP_NUM_THREADS": "1",
        **env_vars,
    }
    return subprocess.Popen(
        [sys.executable, "-m", "drake_teleop.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _wait_for(proc, path: Path, timeout: float) -> None:
    t0 = time.monotonic()
    while not path.exists():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"exited with {proc.returncode} before {path.name}:\n{out}\n{err}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail(f"no {path.name} after {timeout} s")
        time.sleep(0.2)


def _interrupt(proc, timeout: float = 120.0, sig=signal.SIGINT):
    proc.send_signal(sig)
    t0 = time.monotonic()
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err, time.monotonic() - t0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_valve_ctrl_c_keeps_finished_trials_and_marks_the_running_one(tmp_path, sig):
    out = tmp_path / "run"
    args = ["valve", "--method", "iterative", "--trials", "3", "--valves", "1", "--out", str(out)]
    proc = _start(args, tmp_path)
    _wait_for(proc, out / "logs" / "iterative_trial0.npz", timeout=400)
    time.sleep(6.0)  # into trial 1's simulation (its fit and set-up take ~1-2 s)
    rc, stdout, stderr, _ = _interrupt(proc, sig=sig)
    assert rc == 130, stderr
    assert "Traceback" not in stderr
    assert f"{sig.name}: stopping" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False
    status = [t["status"] for t in summary["trials"]]
    assert status == ["ok", "interrupted", "not_run"]
    # The finished trial's metrics are there, and summarised.
    first = summary["trial_metrics"]["iterative"][0]
    assert first["complete"] is True and first["duration_s"] > 5
    assert summary["methods"]["iterative"]["trials"] == status.count("ok")
    # The running trial's log holds what was simulated, marked incomplete.
    k = status.index("interrupted")
    rec = summary["trials"][k]
    with np.load(out / rec["log"]) as z:
        assert not bool(z["complete"])
        t = z["local_ee_pose_t"]
        assert 0 < t[-1] < first["duration_s"]
    assert rec["partial_metrics"]["complete"] is False
    with np.load(out / "logs" / "iterative_trial0.npz") as z:
        assert bool(z["complete"])
    # Plots from what exists; no half-written (temporary) file anywhere.
    for name in ("fig6_iterative.png", "valve_angles.png", "operator_force.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.rglob("*.tmp"))
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["end_time"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_bilateral_ctrl_c_writes_a_partial_summary_and_plots(tmp_path, sig):
    out = tmp_path / "run"
    proc = _start(["bilateral", "--duration", "120", "--out", str(out)], tmp_path)
    _wait_for(proc, out / "manifest.json", timeout=300)
    time.sleep(4.0)
    rc, stdout, stderr, _ = _interrupt(proc, sig=sig)
    assert rc == 130, stderr
    assert f"{sig.name}: stopping" in stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["requested_s"] == 120
    assert 0 < summary["simulated_s"] < 120
    assert summary["real_time_factor"] > 0
    for name in ("ee_trajectories.png", "operator_force.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"


def test_a_second_ctrl_c_exits_at_once(tmp_path):
    out = tmp_path / "run"
    proc = _start(["bilateral", "--duration", "120", "--out", str(out)], tmp_path)
    _wait_for(proc, out / "manifest.json", timeout=300)
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "second SIGINT: exiting now" in err or "SIGINT: stopping" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_toy2d_ctrl_c_keeps_the_fitted_mappings(tmp_path, sig):
    out = tmp_path / "run"
    args = ["toy2d", "--ns", "1", "10", "--methods", "iterative", "nn", "--out", str(out)]
    proc = _start([*args, "--repeats", "20", "--max-seconds", "300"], tmp_path)
    _wait_for(proc, out / "iterative_ns1.npz", timeout=300)
    time.sleep(1.0)  # the NN fit of N_s = 1 is training now
    rc, stdout, stderr, _ = _interrupt(proc, sig=sig)
    assert rc == 130, stderr
    assert "Traceback" not in stderr
    results = json.loads((out / "results.json").read_text())
    assert results["complete"] is False
    done = [(r["method"], r["ns"]) for r in results["rows"]]
    assert done[0] == ("iterative", 1) and ("iterative", 10) not in done
    # Every finished fit is kept as a loadable file; the interrupted one is not written.
    for method, ns in done:
        m = load_mapping(out / f"{method}_ns{ns}.npz")
        assert m.fit_report.converged
    assert ("nn", 1) in done or not (out / "nn_ns1.npz").exists()
    assert not list(out.glob("*.tmp"))
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"


def _start_watching_stderr(args, tmp_path):
    """Start the command with a thread that collects its stderr as it comes."""
    proc = _start(args, tmp_path)
    chunks: list[str] = []

    def read():
        for chunk in iter(lambda: proc.stderr.read(1), ""):
            chunks.append(chunk)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    return proc, chunks, reader


def test_valve_ctrl_c_during_nn_training_caches_nothing(tmp_path):
    out, cache = tmp_path / "run", tmp_path / "cache"
    proc, chunks, reader = _start_watching_stderr(
        ["valve", "--method", "nn", "--trials", "1", "--valves", "1", "--out", str(out)], tmp_path
    )
    # The signal goes the moment the progress bar says the fit began: a fixed sleep after
    # the manifest raced the training, which converges in ~1-2 s on a fast machine.
    t0 = time.monotonic()
    while "fitting" not in "".join(chunks):
        if proc.poll() is not None or time.monotonic() - t0 > 300:
            proc.kill()
            pytest.fail("the fit never started:\n" + "".join(chunks))
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    proc.stdout.read()
    proc.wait(timeout=120)
    reader.join(timeout=10)
    rc, stderr = proc.returncode, "".join(chunks)
    assert rc == 130, stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False
    assert [t["status"] for t in summary["trials"]] == ["interrupted"]
    assert summary["methods"] == {}
    # The training stopped early (it says so) and its unconverged mapping is not cached.
    assert "FlowMapping.fit was interrupted" in stderr
    assert "not cached" in stderr
    assert not cache.exists() or not list(cache.glob("flow_*.npz"))
    assert not list(out.rglob("*.tmp"))


def _rows(path: Path) -> int:
    return max(0, len(path.read_text().splitlines()) - 1) if path.exists() else 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sweep_signal_keeps_the_rows_and_writes_an_incomplete_aggregate(tmp_path, sig):
    spec = tmp_path / "three.yaml"
    spec.write_text("name: three\nscene: default\nmethods: [direct]\ntrials: 3\nvalves: 1\n")
    out = tmp_path / "out"
    args = ["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-progress"]
    proc = _start(args, tmp_path)
    _wait_for(proc, out / "results.csv", timeout=400)  # the first trial's row
    time.sleep(2.0)  # the worker is inside the second trial
    rc, stdout, stderr, took = _interrupt(proc, sig=sig)
    assert rc == 130, stderr
    assert f"drake-teleop sweep: {sig.name}: stopping" in stderr
    assert f"interrupted by {sig.name}" in stderr and "Traceback" not in stderr
    assert took < 30  # the cluster's shutdown included
    status = json.loads((out / "status.json").read_text())
    rows = _rows(out / "results.csv")
    assert status == {
        "complete": False,
        "stop_reason": f"interrupted ({sig.name})",
        "trials": 3,
        "rows": rows,
    }
    assert 1 <= rows < 3
    assert "**Incomplete**: interrupted by" in (out / "aggregate.md").read_text()
    assert json.loads((out / "aggregate.json").read_text())[0]["ok"] == rows
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


def _wait_for_line(proc, prefix: str, timeout: float) -> list[str]:
    """Read ``proc``'s stdout until a line starts with ``prefix``; returns the lines."""
    lines: list[str] = []
    found = threading.Event()

    def read():
        for line in proc.stdout:
            lines.append(line.rstrip("\n"))
            if line.startswith(prefix):
                found.set()
                return

    threading.Thread(target=read, daemon=True).start()
    if not found.wait(timeout):
        proc.kill()
        pytest.fail(f"no line starting {prefix!r} after {timeout} s: {lines}")
    return lines


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_the_fake_driver_stops_on_a_signal_and_says_what_it_served(tmp_path, sig):
    proc = _start(["fake-panda-driver", "--duration", "600"], tmp_path)
    _wait_for_line(proc, "fake Panda driver on", timeout=120)
    time.sleep(2.0)  # serving: simulating, paced to real time
    rc, stdout, stderr, dt = _interrupt(proc, timeout=30, sig=sig)
    assert rc == 130, stderr
    assert f"drake-teleop fake-panda-driver: {sig.name}: stopping" in stderr
    assert "Traceback" not in stderr
    last = stdout.strip().splitlines()[-1]
    assert last.startswith("simulated ") and last.endswith(f"stopped by {sig.name}"), stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_command_with_nothing_to_save_stops_with_one_line(tmp_path, sig):
    # bench only prints: the signal ends it where it is, status 130, no traceback. With
    # an empty numba cache the signal comes while numba compiles or loads the kernels
    # (as on a clean clone), where a raised KeyboardInterrupt comes out as a SystemError.
    proc = _start(
        ["bench", "--ns", "100", "--repeats", "200000"],
        tmp_path,
        NUMBA_CACHE_DIR=str(tmp_path / "numba"),
    )
    _wait_for_line(proc, "machine:", timeout=120)
    time.sleep(1.0)
    rc, _, stderr, _ = _interrupt(proc, timeout=30, sig=sig)
    assert rc == 130, stderr
    assert stderr.strip().splitlines() == [f"drake-teleop bench: {sig.name}: stopped"]


def test_valve_sigterm_while_fitting_and_building_marks_the_run_interrupted(tmp_path):
    out = tmp_path / "run"
    args = ["valve", "--method", "iterative", "--trials", "1", "--valves", "1", "--out", str(out)]
    proc = _start(args, tmp_path)
    _wait_for(proc, out / "manifest.json", timeout=300)  # the fit and the build follow
    rc, _, stderr, _ = _interrupt(proc, sig=signal.SIGTERM)
    assert rc == 130, stderr
    assert "SIGTERM: stopping" in stderr and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False
    assert [t["status"] for t in summary["trials"]] == ["interrupted"]
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"


def test_reliability_sigterm_keeps_the_finished_rows_marked_incomplete(tmp_path):
    out = tmp_path / "run"
    proc = _start(["reliability", "--quick", "--out", str(out)], tmp_path)
    _wait_for_line(proc, "reliability study", timeout=120)
    time.sleep(3.0)  # fitting, or in the first row's trial
    rc, stdout, stderr, _ = _interrupt(proc, sig=signal.SIGTERM)
    assert rc == 130, stderr
    assert "reliability: SIGTERM: stopping" in stderr and "Traceback" not in stderr
    results = json.loads((out / "results.json").read_text())
    assert results["complete"] is False and results["stop_reason"] == "SIGTERM"
    assert len(results["valve"]) < 6  # the quick study has 6 valve rows
    assert "Incomplete: stopped by SIGTERM" in (out / "RELIABILITY.md").read_text()
