"""``drake-teleop interactive`` driven by a real browser: Debian's headless Chromium (through
selenium, no browser downloaded) drags the page's sliders as a person would; the remote
robot follows through the mapping, the gripper closes, the Stop button ends the session."""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
import time

import numpy as np
import pytest
from pydrake.geometry import Meshcat

from drake_teleop.interactive import page
from drake_teleop.interactive.bench import wait_sim_time
from drake_teleop.interactive.logs import (
    reference_response,
    sim_time_of,
)
from drake_teleop.interactive.session import build_session, run_session
from drake_teleop.tasks.valve import scene as valve_scene

X_SLIDER, GRIPPER_SLIDER, TIME_READOUT = "hand x (m)", "gripper width (m)", "sim time (s)"


def _command(*args):
    return [sys.executable, "-m", "drake_teleop.cli", "interactive", *args]


def _run_session(args, signal_name=None, *, after_s=1.0, wait_for="simulating"):
    """Runs ``drake-teleop interactive ARGS`` to its end, or sends it ``signal_name``
    ``after_s`` seconds after it prints a line starting with ``wait_for`` (its
    simulation's start); ``(exit status, stderr, when the signal was sent or None)``."""
    import signal

    proc = subprocess.Popen(
        _command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    t_signal = None
    try:
        if signal_name is not None:
            for line in proc.stdout:
                if line.startswith(wait_for):
                    break
            time.sleep(after_s)
            proc.send_signal(getattr(signal, signal_name))
            t_signal = time.monotonic()
        _, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, stderr, t_signal


def _angle_deg(a, b) -> float:
    c = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _at(logs, name, t):
    """The logged ``name`` at simulated time ``t`` (the sample at or before it)."""
    k = np.searchsorted(logs[f"{name}_t"], t, side="right") - 1
    return logs[name][max(k, 0)]


@pytest.mark.slow
def test_a_person_drags_the_sliders_and_the_remote_robot_follows(tmp_path):
    out = tmp_path / "out"
    err = open(tmp_path / "stderr.txt", "w")  # tqdm's bar; a pipe could fill and block
    proc = subprocess.Popen(
        # 5 frames a second: headless software WebGL on a shared 2-core machine keeps up.
        _command("--duration", "120", "--port", "0", "--fps", "5", "--out", str(out)),
        stdout=subprocess.PIPE,
        stderr=err,
        text=True,
    )
    driver = None
    try:
        url = None
        for line in proc.stdout:
            if m := re.search(r"Meshcat: (http://\S+)", line):
                url = m.group(1)
            if line.startswith("waiting for a browser"):
                break
        assert url, "the command printed no Meshcat URL"
        driver = page.chromium(width=1000, height=600)
        # The simulation starts once the page is connected.
        page.open_page(driver, url, control=TIME_READOUT)
        page.throttle_rendering(driver)
        page.record_changes(driver, X_SLIDER)
        page.record_changes(driver, GRIPPER_SLIDER)
        t = wait_sim_time(driver, 1.0, proc)

        # Press on the x slider's knob, hold still while the robot settles, then drag the
        # knob 5 cm to the right (+x) and let go.
        x0 = page.value(driver, X_SLIDER)
        grip = page.press(driver, X_SLIDER)
        t = wait_sim_time(driver, t + 1.0, proc)
        x_pressed = page.value(driver, X_SLIDER)
        page.drag_to(driver, X_SLIDER, x0 + 0.05, grip, steps=1)
        t = wait_sim_time(driver, t + 0.25, proc)
        page.screenshot(driver, out / "interactive_page.png")
        t = wait_sim_time(driver, t + 2.0, proc)
        x_dragged = page.value(driver, X_SLIDER)

        # Drag the gripper slider to closed.
        grip = page.press(driver, GRIPPER_SLIDER)
        page.drag_to(driver, GRIPPER_SLIDER, 0.0, grip, steps=4)
        wait_sim_time(driver, t + 1.5, proc)
        page.check_not_reloaded(driver)
        x_changes = page.changes(driver, X_SLIDER)
        gripper_changes = page.changes(driver, GRIPPER_SLIDER)

        # The Stop button ends the session; the command writes its outputs and exits.
        page.click_button(driver, "Stop")
        rc = proc.wait(timeout=120)
    finally:
        if driver is not None:
            driver.quit()
        if proc.poll() is None:
            proc.kill()
        err.close()
    assert rc == 0, (tmp_path / "stderr.txt").read_text()[-2000:]

    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "stop button"
    logs = dict(np.load(out / "logs" / "interactive_iterative.npz"))
    from drake_teleop.mappings import load_mapping

    mapping = load_mapping(out / "mapping_iterative.npz")

    # The page sent the drag: the slider went ~5 cm up in one move, the gripper to 0.
    assert abs(x_dragged - (x0 + 0.05)) < 0.006, (x0, x_dragged)
    assert gripper_changes and gripper_changes[-1][1] == 0.0
    t_drag_wall = next(tw for tw, v in x_changes if v > x_pressed + 0.02)
    t_drag = sim_time_of(logs, t_drag_wall)

    # The hand target moved along +x only, by what the slider moved.
    target_before = _at(logs, "operator_hand_target", t_drag - 0.05)
    target_after = _at(logs, "operator_hand_target", t_drag + 1.5)
    np.testing.assert_allclose(
        target_after[:3] - target_before[:3], [x_dragged - x_pressed, 0, 0], atol=1e-9
    )

    # The local hand followed the spring toward +x ...
    p_l0 = _at(logs, "local_ee_pose", t_drag)[:3]
    p_l1 = _at(logs, "local_ee_pose", t_drag + 1.5)[:3]
    dp_local = p_l1 - p_l0
    assert dp_local[0] > 0.02, dp_local
    assert _angle_deg(dp_local, np.array([1.0, 0.0, 0.0])) < 30.0, dp_local
    # ... and the remote hand moved the way the mapping's Jacobian predicts.
    dp_remote = (
        _at(logs, "remote_ee_pose", t_drag + 1.5)[:3] - _at(logs, "remote_ee_pose", t_drag)[:3]
    )
    predicted = mapping.jacobian(p_l0) @ dp_local
    assert np.linalg.norm(dp_remote) > 0.5 * np.linalg.norm(predicted)
    angle = _angle_deg(dp_remote, predicted)
    assert angle < 20.0, (dp_remote, predicted, angle)

    # The gripper slider closed the remote gripper (it was open before).
    t_close = sim_time_of(logs, gripper_changes[0][0])
    assert _at(logs, "remote_gripper_width", t_close - 0.05)[0] > 0.07
    assert logs["remote_gripper_width"][-1, 0] < 0.01
    assert logs["gripper_command"][-1, 0] == 0.0

    # Input latency: from the page sending the drag to the remote reference moving.
    response = reference_response(logs, t_drag_wall, predicted)
    assert response is not None, "the remote reference never answered the drag"
    latency_ms = 1e3 * (response[0] - t_drag_wall)
    assert 0 < latency_ms < 500, latency_ms
    (out / "latency.json").write_text(
        json.dumps(
            {
                "latency_ms": latency_ms,
                "real_time_factor": summary["duration"]["real_time_factor"],
                "jacobian_angle_deg": angle,
            }
        )
    )
    print(f"input latency {latency_ms:.1f} ms; remote direction within {angle:.1f} deg of J dx")

    # What the person saw: a screenshot of the page, and the replay for later.
    from PIL import Image

    shot = np.asarray(Image.open(out / "interactive_page.png").convert("RGB"), dtype=float)
    assert shot.shape[0] > 300 and shot.shape[1] > 500
    assert shot.std() > 10.0  # not a blank page
    html = (out / "replay_iterative.html").read_text()
    assert "drake/remote" in html or len(html) > 100_000


def test_the_remote_world_stands_beside_the_local_one_after_initialization():
    """MeshcatVisualizer deletes ``drake/remote`` (its offset too) when a simulation
    initializes; the diagram puts the offset back, so replays show both worlds side by
    side, and frames both with the camera."""
    from pydrake.geometry import Meshcat

    from drake_teleop.mappings import DirectMapping
    from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
    from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
    from drake_teleop.teleop.meshcat_view import camera_framing

    meshcat = Meshcat(0)
    config = BilateralTeleopConfig(meshcat_offset=[0.0, 1.7, 0.0])
    handles = MakeBilateralTeleopDiagram(
        config, DirectMapping.identity(3), script=None, meshcat=meshcat
    )
    handles.create_simulator()
    packed = meshcat._GetPackedTransform("drake/remote")
    # The 4x4 column-major matrix, msgpack float64s: its translation's y is the offset.
    assert struct.pack(">d", 1.7) in packed
    camera, target = camera_framing(config)
    # The target lies between the two bases; the camera in front (+x) and above.
    assert 0.0 < target[1] < 1.7 and camera[0] > target[0] and camera[2] > target[2]
    assert meshcat._GetPackedProperty("/Cameras/default/rotated/<object>", "position")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--duration", "-1"], "--duration must be a positive"),
        (["--port", "80"], "--port must be 0 or in 1024..65535"),
        (["--fps", "0"], "--fps must be in 1..64"),
        (["--scene", "no_such_scene"], "no_such_scene"),
        (["--record", "--record-rate-hz", "2.5"], "--record-rate-hz must be a whole number"),
        (["--cameras", "scene"], "--cameras needs --record"),
        (["--record-rate-hz", "15"], "--record-rate-hz needs --record"),
    ],
)
def test_bad_options_fail_with_one_line_and_status_2(tmp_path, args, message):
    r = subprocess.run(
        _command(*args, "--out", str(tmp_path / "o")), capture_output=True, text=True
    )
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()  # refused before anything was written


@pytest.mark.parametrize("inside", [False, True])
def test_record_to_a_file_is_one_line_before_anything_is_written(tmp_path, inside):
    import importlib.util

    a_file = tmp_path / "not_a_folder"
    a_file.write_text("x")
    target = a_file / "dataset" if inside else a_file
    r = subprocess.run(
        _command("--record-to", str(target), "--out", str(tmp_path / "o")),
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    if importlib.util.find_spec("lerobot") is None:  # refused first for the package
        assert "needs the lerobot package" in r.stderr
    elif inside:
        assert f"--record-to {target}: cannot be created ({a_file} is not a" in r.stderr
    else:
        assert f"--record-to {target}: a file, not a folder" in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("how", "duration"), [("duration", 2.0), ("duration", 0.5), ("SIGTERM", None)]
)
@pytest.mark.slow
def test_a_recorded_session_is_one_episode_that_loads_back(tmp_path, how, duration):
    """``--record``: the session is one episode of a LeRobot dataset in its folder, whether
    it ends by its duration or by a signal, with a frame every 1/30 s of simulated time
    whose recorded states are the session's logs at that time (0.5 s: ten 50 ms steps
    summed would fall short of 0.5 by a rounding error and lose the frame at 0.5 s)."""

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from drake_teleop.recording.dataset import EPISODES_FILE, REPO_ID

    out = tmp_path / "out"
    args = ["--no-wait", "--port", "0", "--method", "direct", "--record", "--out", str(out)]
    if how == "duration":
        args += ["--duration", str(duration)]
    rc, stderr, _ = _run_session(args, None if how == "duration" else how, after_s=2.0)
    assert rc == (0 if how == "duration" else 130), stderr
    summary = json.loads((out / "summary.json").read_text())
    sim_s = summary["duration"]["sim_time_s"]
    if how == "duration":
        assert sim_s == duration  # exactly: the loop steps on the 50 ms grid
    assert summary["recording"]["episode_index"] == 0

    ds = LeRobotDataset(REPO_ID, root=out / "dataset", video_backend="pyav")
    assert ds.num_episodes == 1
    # A frame at k / 30 s for every k with k / 30 <= the simulated time.
    assert ds.num_frames == int(np.floor(sim_s * 30 + 1e-6)) + 1
    t = np.array([float(ds[k]["timestamp"]) for k in range(ds.num_frames)])
    np.testing.assert_allclose(t, np.arange(ds.num_frames) / 30.0, atol=1e-6)
    state = np.stack([ds[k]["observation.state"].numpy() for k in range(ds.num_frames)])
    action = np.stack([ds[k]["action"].numpy() for k in range(ds.num_frames)])
    state_names = ds.features["observation.state"]["names"]
    action_names = ds.features["action"]["names"]
    logs = np.load(out / "logs" / "interactive_direct.npz")
    # The same features as a valve recording's, the operator's signals included.
    for name in ("operator_wrench.fx", "remote_ee_pose.x", "local_gripper_width"):
        assert name in state_names
    for name in ("operator_hand_target.x", "gripper_command", "remote_reference_pose.x"):
        assert name in action_names
    # Recorded = logged at the same simulated times (the loggers sample every 10 ms,
    # so the frames at k / 30 s land on every third log sample with k divisible by 3).
    # Nobody drags the page here: the wrench stays ~0 and the hand target at its start,
    # which is not zero, so a recorder input left unfed would show.
    for feature, names, key, parts in (
        (state, state_names, "remote_ee_pose", ("x", "y", "z", "qw", "qx", "qy", "qz")),
        (state, state_names, "operator_wrench", ("tx", "ty", "tz", "fx", "fy", "fz")),
        (action, action_names, "operator_hand_target", ("x", "y", "z", "qw", "qx", "qy", "qz")),
    ):
        cols = [names.index(f"{key}.{p}") for p in parts]
        for k in range(0, ds.num_frames, 3):
            logged = _at(logs, key, k / 30.0 + 1e-9)
            np.testing.assert_allclose(feature[k, cols], logged, atol=1e-5, err_msg=f"{key} {k}")
    assert np.abs(action[:, action_names.index("operator_hand_target.x")]).min() > 0.1
    meta = [json.loads(line) for line in (out / "dataset" / EPISODES_FILE).read_text().splitlines()]
    (m,) = meta
    assert m["source"] == "interactive" and m["method"] == "direct"
    assert m["length"] == ds.num_frames and m["complete"] is (how == "duration")
    assert m["stop_reason"] == summary["stop_reason"] and m["success"] is False
    assert (out / "dataset" / m["mapping_file"]).is_file()


def _msgpack(x) -> bytes:
    """A minimal MessagePack encoder (maps, strings, floats, ints, lists): the page's
    websocket messages, for Meshcat's ``_InjectWebsocketMessage``."""
    if isinstance(x, dict):
        return bytes([0x80 | len(x)]) + b"".join(_msgpack(k) + _msgpack(v) for k, v in x.items())
    if isinstance(x, list):
        return bytes([0x90 | len(x)]) + b"".join(_msgpack(v) for v in x)
    if isinstance(x, str):
        b = x.encode()
        return bytes([0xD9, len(b)]) + b
    if isinstance(x, bool):
        return b"\xc3" if x else b"\xc2"
    if isinstance(x, int):
        return b"\xd3" + struct.pack(">q", x)
    return b"\xcb" + struct.pack(">d", float(x))


def test_the_operator_reads_the_page_controls_into_its_state():
    """Slider, gamepad, Reset and Stop messages (as the page sends them) move the hand
    target, and the spring pulls the end effector toward it."""
    from pydrake.geometry import Meshcat
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator

    from drake_teleop.operators.meshcat_operator import MeshcatOperator
    from drake_teleop.operators.meshcat_operator_config import MeshcatOperatorConfig
    from drake_teleop.robots.panda import add_panda

    plant = MultibodyPlant(1e-3)
    panda = add_panda(plant)
    plant.Finalize()
    meshcat = Meshcat(0)
    X_WE0 = RigidTransform(RollPitchYaw(np.pi, 0.0, 0.0), [0.3, 0.0, 0.5])
    config = MeshcatOperatorConfig()
    op = MeshcatOperator(meshcat, plant, panda.end_effector_frame, X_WE0, config)
    sim = Simulator(op)
    ctx = sim.get_mutable_context()
    pose0 = np.r_[X_WE0.translation(), X_WE0.rotation().ToQuaternion().wxyz()]
    op.GetInputPort("ee_pose").FixValue(ctx, pose0)
    op.GetInputPort("ee_velocity").FixValue(ctx, np.zeros(6))
    sim.Initialize()

    def target():
        return op.GetOutputPort("hand_target").Eval(ctx)

    np.testing.assert_allclose(target(), pose0, atol=1e-12)
    # The person drags x by 2 cm: the target follows, and the spring pulls with K dx.
    meshcat._InjectWebsocketMessage(
        _msgpack({"type": "slider", "name": "hand x (m)", "value": 0.32})
    )
    sim.AdvanceTo(0.01)
    np.testing.assert_allclose(target()[:3], [0.32, 0.0, 0.5], atol=1e-12)
    wrench = op.GetOutputPort("wrench").Eval(ctx)
    np.testing.assert_allclose(wrench[3:], [config.hand.stiffness * 0.02, 0, 0], atol=1e-9)
    np.testing.assert_allclose(wrench[:3], 0.0, atol=1e-9)
    # The left stick pushed up for 0.1 s moves the target +x at gamepad_speed.
    pad = {"index": 0, "button_values": [0.0] * 8, "axes": [0.0, -1.0, 0.0, 0.0]}
    meshcat._InjectWebsocketMessage(_msgpack({"type": "gamepad", "name": "", "gamepad": pad}))
    sim.AdvanceTo(0.11)
    pad["axes"] = [0.0, 0.0, 0.0, 0.0]
    meshcat._InjectWebsocketMessage(_msgpack({"type": "gamepad", "name": "", "gamepad": pad}))
    sim.AdvanceTo(0.12)
    moved = target()[0] - 0.32
    assert abs(moved - config.gamepad_speed * 0.1) < 2 * config.gamepad_speed * config.update_period
    assert meshcat.GetSliderValue("hand x (m)") == pytest.approx(target()[0], abs=0.001)
    # Reset puts the target back at the start pose; Stop raises the stop output.
    assert op.GetOutputPort("stop").Eval(ctx)[0] == 0.0
    meshcat._InjectWebsocketMessage(_msgpack({"type": "button", "name": "Reset hand"}))
    meshcat._InjectWebsocketMessage(_msgpack({"type": "button", "name": "Stop"}))
    sim.AdvanceTo(0.13)
    np.testing.assert_allclose(target(), pose0, atol=1e-12)
    assert op.GetOutputPort("stop").Eval(ctx)[0] == 1.0
    op.delete_controls()
    assert "hand x (m)" not in meshcat.GetSliderNames()


@pytest.mark.parametrize("how", ["duration", "SIGINT", "SIGTERM"])
@pytest.mark.slow
def test_the_session_ends_by_duration_or_a_signal_and_writes_its_outputs(tmp_path, how):

    out = tmp_path / "out"
    args = ["--no-wait", "--port", "0", "--method", "direct", "--out", str(out)]
    if how == "duration":
        args += ["--duration", "0.3"]
    rc, stderr, t_signal = _run_session(args, None if how == "duration" else how, after_s=1.0)
    summary = json.loads((out / "summary.json").read_text())
    sim_s = summary["duration"]["sim_time_s"]
    manifest = json.loads((out / "manifest.json").read_text())
    if how == "duration":
        assert rc == 0
        assert summary["stop_reason"] == "duration" and summary["complete"] is True
        assert sim_s == pytest.approx(0.3)
        assert manifest["status"] == "stopped (duration)"
    else:
        # Stopped within a second (the outputs' writing included, well under 30 s), exit
        # status 130, the signal named in its line and in the summary, marked incomplete.
        assert time.monotonic() - t_signal < 30
        assert rc == 130, stderr
        assert f"drake-teleop interactive: {how}: stopping" in stderr
        assert "Traceback" not in stderr
        assert summary["stop_reason"] == f"interrupted ({how})"
        assert summary["complete"] is False
        # ~1 s of real time ran before the signal: paced to real time, slower on a busy
        # machine (0.3 s of it on two cores shared with three other jobs).
        assert 0 < sim_s < 1.0 + 2.0
        assert manifest["status"] == "interrupted"
    logs = np.load(out / "logs" / "interactive_direct.npz")
    # The logs reach the end of the session (10 ms logging period).
    assert logs["remote_ee_pose_t"][-1] == pytest.approx(sim_s, abs=0.011)
    assert (out / "replay_direct.html").stat().st_size > 100_000
    assert manifest["end_time"]
    assert (
        manifest["options"]["method"] == "direct" and "turn_deg" in manifest["config"]["scene_yaml"]
    )


@pytest.mark.slow
def test_sigterm_while_waiting_for_a_page_writes_an_empty_incomplete_session(tmp_path):
    out = tmp_path / "out"
    args = ["--port", "0", "--method", "direct", "--out", str(out)]
    rc, stderr, _ = _run_session(args, "SIGTERM", after_s=0.0, wait_for="waiting for a browser")
    assert rc == 130, stderr
    assert "drake-teleop interactive: SIGTERM: stopping" in stderr and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "interrupted (SIGTERM) before a page connected"
    assert summary["complete"] is False and summary["duration"]["sim_time_s"] == 0.0
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"


def test_a_short_session_in_this_process_writes_its_outputs(tmp_path):
    """build_session and run_session without the command's process or a page: 0.2
    simulated seconds with nobody at the controls."""
    out = tmp_path / "out"
    scene = valve_scene.load_scene("default")
    session = build_session(scene, "direct", Meshcat(0), use_cache=False, fps=5)
    summary = run_session(session, out=out, duration=0.2, progress=False)
    assert summary["stop_reason"] == "duration" and summary["method"] == "direct"
    assert summary["duration"]["sim_time_s"] == pytest.approx(0.2)
    assert summary["hand_target_changes"] == 0  # nobody moved a control
    assert json.loads((out / "summary.json").read_text())["stop_reason"] == "duration"
    assert (out / "replay_direct.html").stat().st_size > 100_000
    logs = dict(np.load(out / "logs" / "interactive_direct.npz"))
    assert logs["remote_ee_pose_t"][-1] == pytest.approx(0.2, abs=0.011)
    # The simulated time at a wall-clock instant, clamped to the session's ends.
    wall = logs["wall_clock"]
    assert sim_time_of(logs, wall[0] - 1.0) == logs["wall_clock_t"][0]
    assert sim_time_of(logs, wall[-1] + 1.0) == pytest.approx(0.2)


def test_the_reference_response_is_the_first_change_that_moves_along_the_direction():
    changes = np.zeros((4, 13))
    changes[:, 0] = [0.0, 0.0, 5e-5, 1e-3]  # x: still, still, under the threshold, moved
    logs = {
        "remote_reference_change_wall": np.array([10.0, 11.0, 12.0, 13.0]),
        "remote_reference_change_t": np.array([0.0, 0.1, 0.2, 0.3]),
        "remote_reference_change": changes,
    }
    assert reference_response(logs, 11.5, [2.0, 0.0, 0.0]) == (13.0, 0.3)
    assert reference_response(logs, 11.5, [-1.0, 0.0, 0.0]) is None  # the other way
    assert reference_response(logs, 9.0, [1.0, 0.0, 0.0]) is None  # before any reference


class _Page:
    """A driver whose page answers the readout with the next of ``readouts``."""

    def __init__(self, readouts, opened=True):
        self.readouts, self.opened = list(readouts), opened

    def execute_script(self, script, *args):
        if "__drake_teleop_opened" in script:
            return self.opened
        return self.readouts.pop(0) if len(self.readouts) > 1 else self.readouts[0]


class _Process:
    def __init__(self, returncode=None):
        self.returncode = returncode

    def poll(self):
        return self.returncode


def test_waiting_for_the_sim_time_readout_stops_when_the_session_cannot_reach_it():
    assert wait_sim_time(_Page([0.0, 0.1, 0.35, 0.5]), 0.3, _Process()) == 0.35
    with pytest.raises(RuntimeError, match="ended early"):
        wait_sim_time(_Page([0.0]), 0.3, _Process(returncode=1))
    with pytest.raises(page.PageReloaded):
        wait_sim_time(_Page([0.0], opened=False), 0.3, _Process())
    with pytest.raises(TimeoutError, match="stuck at 0.1"):
        wait_sim_time(_Page([0.1]), 0.3, _Process(), timeout=0.0)


@pytest.mark.slow
def test_a_valve_task_drives_its_scene(tmp_path):
    """``--task valve_large``: the session runs the task's scene, the shipped large one."""
    import dataclasses

    out = tmp_path / "out"
    args = ["--task", "valve_large", "--no-wait", "--port", "0", "--method", "direct"]
    r = subprocess.run(
        _command(*args, "--duration", "0.2", "--out", str(out)),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "interactive: scene 'valve_large', method 'direct'" in r.stdout
    summary = json.loads((out / "summary.json").read_text())
    task_scene = valve_scene.load_scene("valve_large")
    assert summary["scene"] == json.loads(json.dumps(dataclasses.asdict(task_scene)))
    # The large scene's blocks, not the default scene's.
    large, default = valve_scene.load_scene("large"), valve_scene.load_scene("default")
    assert summary["scene"]["remote"]["block_size"] == list(large.remote.block_size)
    assert list(large.remote.block_size) != list(default.remote.block_size)
    assert summary["duration"]["sim_time_s"] == pytest.approx(0.2)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["options"]["task"] == "valve_large" and manifest["options"]["scene"] is None


def _start_verdict(task, base):
    """The task's remote predicates on the objects where the task places them."""
    import copy

    from drake_teleop.tasks.schema.success import evaluate_success

    t = copy.deepcopy(task)
    for s in t.success:
        s.side = "remote"
    return evaluate_success(t, {"remote": {}}, base=base)


def test_a_pick_session_nobody_drives_ends_with_its_task_not_done(tmp_path):
    """A pick-and-place session's summary judges the task's predicates on the remote
    objects at the end: untouched, the peg is where it started, not in its hole."""
    from drake_teleop.interactive.pick_session import build_pick_session
    from drake_teleop.tasks.schema import load_task, task_path

    path = task_path("peg_in_hole")
    task = load_task(path)
    session = build_pick_session(task, "iterative", Meshcat(0), base=path.parent, fps=5)
    summary = run_session(session, out=tmp_path / "out", duration=0.2, progress=False)
    assert summary["scene"] is None and summary["valve_angles"] == {"local": {}, "remote": {}}
    verdict = summary["task"]
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["task"] == verdict
    assert verdict["name"] == "peg_in_hole" and verdict["success"] is False
    start = _start_verdict(task, path.parent)
    assert [(c["check"], c["ok"]) for c in verdict["checks"]] == [
        (c["check"], c["ok"]) for c in start
    ]
    assert [c["ok"] for c in verdict["checks"]] == [False, True, True]  # not in the hole
    # The peg rests where the task put it (it settles by well under a millimetre).
    at_start = next(c for c in start if c["check"] == "at_frame")
    assert verdict["placement_error_m"] == pytest.approx(at_start["distance_m"], abs=1e-3)
    assert verdict["placement_error_m"] > 0.1
    # The iterative mapping's local world holds the objects too: judged there as well.
    assert len(verdict["local_checks"]) == len(verdict["checks"])


@pytest.mark.slow
def test_a_person_at_the_page_puts_the_peg_in_its_hole(tmp_path):
    """The page's slider messages (as a person's drags send them) move the local hand
    through the peg task's plan and close and open the gripper; the remote robot puts the
    remote peg into its hole through the mapping, judged a success at the end."""
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.systems.analysis import Simulator

    from drake_teleop.interactive.pick_session import build_pick_session
    from drake_teleop.operators.meshcat_operator import SLIDERS
    from drake_teleop.tasks.operator_plan import plan_goals
    from drake_teleop.tasks.schema import load_task, task_path
    from drake_teleop.tasks.valve.script import GRIPPER_CLOSED_M, GRIPPER_OPEN_M

    path = task_path("peg_in_hole")
    task = load_task(path)
    mc = Meshcat(0)
    session = build_pick_session(task, "iterative", mc, base=path.parent, fps=5)
    sim = Simulator(session.diagram)
    ctx = sim.get_mutable_context()
    session.teleop.initialize_holds(ctx)
    sim.Initialize()
    values = np.array([mc.GetSliderValue(name) for name in SLIDERS])
    X_WE0 = RigidTransform(RollPitchYaw(np.deg2rad(values[3:6])), values[:3])

    def drag(target, seconds):
        """Drag every slider from where it is to ``target`` in ``seconds``, 50 steps a
        second."""
        nonlocal values
        n = max(1, round(seconds / 0.02))
        start = values.copy()
        for k in range(1, n + 1):
            values = start + (target - start) * k / n
            for name, v in zip(SLIDERS, values, strict=True):
                mc._InjectWebsocketMessage(_msgpack({"type": "slider", "name": name, "value": v}))
            sim.AdvanceTo(ctx.get_time() + 0.02)

    # The scripted operator's sub-goals are where a person would bring the hand.
    for g in plan_goals(task, method="iterative", home_X_WE=X_WE0, base=path.parent):
        rpy = np.rad2deg(RollPitchYaw(g.X_WE.rotation()).vector())
        rpy = values[3:6] + (rpy - values[3:6] + 180.0) % 360.0 - 180.0  # no wrap-around
        width = GRIPPER_CLOSED_M if g.gripper_closed else GRIPPER_OPEN_M
        drag(np.r_[g.X_WE.translation(), rpy, width], g.duration_s)
        sim.AdvanceTo(ctx.get_time() + g.hold_s + 0.3)
    sim.AdvanceTo(ctx.get_time() + 0.5)
    verdict = session.judge(ctx)
    assert verdict["success"] is True, verdict["checks"]
    assert verdict["placement_error_m"] < 0.005
    # The peg had to be carried: it started far from its hole.
    at_start = next(c for c in _start_verdict(task, path.parent) if c["check"] == "at_frame")
    assert at_start["distance_m"] > 0.1


@pytest.mark.slow
def test_the_command_drives_a_pick_task_and_writes_its_verdict(tmp_path):
    out = tmp_path / "out"
    args = ["--task", "peg_in_hole", "--no-wait", "--port", "0", "--method", "direct"]
    r = subprocess.run(
        _command(*args, "--duration", "0.2", "--fps", "5", "--out", str(out)),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "interactive: pick-and-place task 'peg_in_hole', method 'direct'" in r.stdout
    assert "task 'peg_in_hole': not done (2 of 3 predicates met; remote placement" in r.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["task"]["success"] is False and summary["task"]["placement_error_m"] > 0.1
    # The direct mapping's local world has no objects: judged on the remote side only.
    assert summary["task"]["local_checks"] is None
    manifest = json.loads((out / "manifest.json").read_text())
    assert "name: peg_in_hole" in manifest["config"]["task_yaml"]
    assert manifest["config"]["task_file"].endswith("peg_in_hole.yaml")
