"""Bad input at every entry point: one line naming the option, file or field; exit 2.

One table per command. Each row runs the CLI in-process (``drake_teleop.cli.main``) and
checks the exit status, that stderr is one line holding the expected fragment (and no
traceback), and that no output folder was made (the check came before any long work).
"""

import json

import numpy as np
import pytest

from drake_teleop.cli import main as cli
from drake_teleop.mappings import (
    DirectMapping,
    MappingFileError,
    load_mapping,
)


def _check(capsys, argv, fragment, never=None):
    capsys.readouterr()
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2, (argv, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert fragment in lines[0], (fragment, lines[0])
    assert "Traceback" not in err
    if never is not None:
        assert not never.exists(), f"{never} was created"
    return lines[0]


def _rewrite_meta(src, dst, change):
    """Copy a mapping file with its JSON metadata changed by ``change(meta)``."""
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"][()]))
    change(meta)
    arrays["meta"] = np.array(json.dumps(meta))
    with open(dst, "wb") as f:
        np.savez(f, **arrays)
    return dst


def _robot_files(d):
    """Bad robot configs, each one edit of the shipped panda.yaml."""
    from drake_teleop.robots.robot_files import ROBOT_DIR

    text = (ROBOT_DIR / "panda.yaml").read_text()
    edits = {
        "robot_nan.yaml": ("q_home: [0.0,", "q_home: [.nan,"),
        "robot_type.yaml": ("\ngripper: panda_hand", "\ngripper: [1, 2]"),
        "robot_workspace.yaml": ("  x: [0.30, 0.70]", "  x: [0.70, 0.30]"),
        "robot_gain.yaml": ("kp: 600.0", "kp: -600.0"),
        "robot_frame.yaml": ("flange_frame: panda_link8", "flange_frame: no_such_frame"),
        "robot_limits.yaml": ("q_home: [0.0,", "q_home: [9.0,"),
        "robot_url.yaml": ("model_url: package://", "model_url: http://"),
    }
    for name, (old, new) in edits.items():
        assert old in text, old
        (d / name).write_text(text.replace(old, new, 1))


#: Rows for --local-robot / --remote-robot, the same in bilateral and valve.
ROBOT_ROWS = [
    (["--remote-robot", "{d}/robot_nan.yaml"], "robot_nan.yaml: field q_home[0] is not a finite"),
    (["--local-robot", "{d}/robot_type.yaml"], "robot_type.yaml is not a valid robot config"),
    (["--remote-robot", "{d}/robot_workspace.yaml"], "workspace x, y, z must each be [low, high]"),
    (["--remote-robot", "{d}/robot_gain.yaml"], "gains: impedance gain kp must be finite"),
    (["--local-robot", "{d}/robot_frame.yaml"], "flange_frame 'no_such_frame' is not a frame"),
    (["--remote-robot", "{d}/robot_limits.yaml"], "is outside panda_joint1's limits"),
    (["--remote-robot", "{d}/robot_url.yaml"], "model_url must be a package:// or file:// URL"),
]


@pytest.fixture
def files(tmp_path):
    """Bad files of every kind, by name."""
    good = DirectMapping.identity(3).save(tmp_path / "good.npz")
    data = good.read_bytes()
    (tmp_path / "truncated.npz").write_bytes(data[: len(data) // 2])
    (tmp_path / "text.npz").write_text("not a mapping\n")
    np.savez(tmp_path / "plain.npz", x=np.arange(3))  # an npz without metadata
    _rewrite_meta(good, tmp_path / "v99.npz", lambda m: m.update(version=99))
    _rewrite_meta(good, tmp_path / "foreign.npz", lambda m: m.update(format="other.tool"))
    _rewrite_meta(good, tmp_path / "kind.npz", lambda m: m.update(kind="spline"))
    _rewrite_meta(good, tmp_path / "report_str.npz", lambda m: m.update(fit_report="fast"))
    report = {"position_error_m": "small", "orientation_error_rad": 0.0}
    report.update(train_time_s=0.1, converged=True)
    _rewrite_meta(good, tmp_path / "report_field.npz", lambda m: m.update(fit_report=report))
    no_conv = {k: v for k, v in report.items() if k != "converged"}
    no_conv["position_error_m"] = 0.0
    _rewrite_meta(good, tmp_path / "report_missing.npz", lambda m: m.update(fit_report=no_conv))
    DirectMapping.identity(2).save(tmp_path / "planar.npz")
    yamls = {
        "unknown_key.yaml": "time_stepp: 0.001\n",
        "wrong_type.yaml": "time_step: fast\n",
        "nan.yaml": "log_period: .nan\n",
        "inf_nested.yaml": "local:\n  gain_scale: .inf\n",
        "negative_step.yaml": "time_step: -0.001\n",
        "negative_box.yaml": "remote:\n  obstacles:\n    - size: [0.1, -0.2, 0.1]\n",
        "short_q0.yaml": "local:\n  q0: [0.0, 0.1]\n",
        "syntax.yaml": "time_step: [0.001, \n",
        "list_for_map.yaml": "local: [1, 2]\n",
        "usb.yaml": "local:\n  interface:\n    kind: usb\n",
        "no_timeout.yaml": "remote:\n  interface:\n    status_timeout: 0.0\n",
        "negative_operator.yaml": "operator:\n  stiffness: -5.0\n",
        "negative_gain.yaml": "remote:\n  gains:\n    kp: -100.0\n",
        "negative_friction.yaml": "remote:\n  valves:\n    - params: {friction_torque: -1.0}\n",
    }
    for name, text in yamls.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "summary.json").write_text("{}")
    _robot_files(tmp_path)
    return tmp_path


BILATERAL = [
    (["--duration", "0"], "argument --duration: must be > 0"),
    (["--duration", "-2"], "argument --duration"),
    (["--duration", "nan"], "--duration: 'nan' is not a finite number"),
    (["--duration", "inf"], "--duration: 'inf' is not a finite number"),
    (["--duration", "ten"], "--duration: 'ten' is not a number"),
    (["--bogus"], "unrecognized arguments: --bogus"),
    (["--mapping", "{d}/missing.npz"], "--mapping: no mapping file at"),
    (["--mapping", "{d}/text.npz"], "text.npz is not a readable drake_teleop mapping file"),
    (["--mapping", "{d}/truncated.npz"], "truncated.npz is not a readable"),
    (["--mapping", "{d}/plain.npz"], "plain.npz is not a drake_teleop mapping file"),
    (["--mapping", "{d}/v99.npz"], "v99.npz has mapping format version 99"),
    (["--mapping", "{d}/foreign.npz"], "foreign.npz is not a drake_teleop mapping file"),
    (["--mapping", "{d}/kind.npz"], "unknown mapping kind 'spline'"),
    (["--mapping", "{d}/report_str.npz"], "fit_report must be a mapping, got str"),
    (["--mapping", "{d}/report_field.npz"], "field 'position_error_m' must be a number"),
    (["--mapping", "{d}/report_missing.npz"], "fit_report has no field 'converged'"),
    (["--mapping", "{d}/planar.npz"], "is a 2D mapping; the bilateral loop needs 3D"),
    (["--config", "{d}/missing.yaml"], "no bilateral config file at"),
    (["--config", "{d}/unknown_key.yaml"], "time_stepp"),
    (["--config", "{d}/wrong_type.yaml"], "wrong_type.yaml is not a valid bilateral config"),
    (["--config", "{d}/nan.yaml"], "field log_period is not a finite number"),
    (["--config", "{d}/inf_nested.yaml"], "field local.gain_scale is not a finite number"),
    (["--config", "{d}/negative_step.yaml"], "time_step must be a positive number"),
    (["--config", "{d}/negative_box.yaml"], "needs 3 positive sizes"),
    (["--config", "{d}/short_q0.yaml"], "local.q0 must be empty (the robot's home) or 7 finite"),
    (["--remote-robot", "ur5"], "unknown robot 'ur5'; shipped robots: ['arm6', 'panda']"),
    (["--local-robot", "{d}/missing.yaml"], "no robot file at"),
    (["--config", "{d}/syntax.yaml"], "syntax.yaml is not a valid bilateral config"),
    (["--config", "{d}/list_for_map.yaml"], "list_for_map.yaml is not a valid bilateral config"),
    (["--config", "{d}/negative_operator.yaml"], "operator parameter stiffness must be"),
    (["--config", "{d}/negative_gain.yaml"], "remote.gains: impedance gain kp must be"),
    (["--config", "{d}/negative_friction.yaml"], "remote.valves[0]: ValveParams.friction_torque"),
    (["--out", "{d}/a_file"], "--out {d}/a_file exists and is not a folder"),
    (["--out", "{d}/full"], "already has summary.json; pass --force"),
    (["--local", "usb"], "argument --local: invalid choice: 'usb'"),
    (["--fake-driver"], "--fake-driver needs --local lcm or --remote lcm"),
    (["--remote", "lcm", "--fake-driver", "--lcm-url", "memq://"], "--lcm-url is for a driver"),
    (["--config", "{d}/usb.yaml"], "local.interface.kind must be one of"),
    (["--config", "{d}/no_timeout.yaml"], "remote.interface.status_timeout must be a positive"),
    *ROBOT_ROWS,
]


@pytest.mark.parametrize("args, fragment", BILATERAL, ids=[" ".join(a) for a, _ in BILATERAL])
def test_bilateral_bad_input(files, capsys, args, fragment):
    args = [a.format(d=files) for a in args]
    out = [] if "--out" in args else ["--out", str(files / "never")]
    _check(capsys, ["bilateral", *args, *out], fragment.format(d=files), files / "never")


@pytest.fixture
def scenes(tmp_path):
    from drake_teleop.tasks.valve import scene as valve_scene

    good = valve_scene.load_scene("default")
    path = tmp_path / "good.yaml"
    valve_scene.save_scene(good, path)
    text = path.read_text()
    out = {
        "unknown_key.yaml": text + "colour: red\n",
        "wrong_type.yaml": text.replace("turn_deg: 90.0", "turn_deg: [1, 2]"),
        "nan.yaml": text.replace("turn_deg: 90.0", "turn_deg: .nan"),
        "negative_size.yaml": text.replace(
            "block_size: [0.28, 0.4, 0.28]", "block_size: [0.28, -0.4, 0.28]", 1
        ),
        "syntax.yaml": "name: [x\n",
        "negative_handle.yaml": text.replace("handle_length: 0.12", "handle_length: -0.12"),
    }
    assert all(v != text for v in out.values())
    # An infinity deep inside: the second local valve's y.
    scene = valve_scene.load_scene("default")
    scene.local.valves[1].xyz[1] = float("inf")
    from pydrake.common.yaml import yaml_dump_typed

    out["inf_valve.yaml"] = yaml_dump_typed(scene)
    for name, t in out.items():
        (tmp_path / name).write_text(t)
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "mine.txt").write_text("keep")
    _robot_files(tmp_path)
    (tmp_path / "notjson.json").write_text("{not json")
    (tmp_path / "toy.json").write_text(
        json.dumps(
            {
                "format": "drake_teleop.common.manifest/1",
                "command": "toy2d",
                "options": {},
                "config": {},
            }
        )
    )
    (tmp_path / "extra_option.json").write_text(
        json.dumps(
            {
                "format": "drake_teleop.common.manifest/1",
                "command": "valve",
                "options": {},
                "config": {
                    "experiment_yaml": "warp_speed: 9\n",
                    "scene_yaml": text,
                    "trials": [{"seed": 1}],
                },
            }
        )
    )
    (tmp_path / "no_trials.json").write_text(
        json.dumps(
            {
                "format": "drake_teleop.common.manifest/1",
                "command": "valve",
                "options": {},
                "config": {"experiment_yaml": "{}\n", "scene_yaml": text},
            }
        )
    )
    return tmp_path


VALVE = [
    (["--trials", "0"], "argument --trials: must be >= 1, got 0"),
    (["--trials", "two"], "argument --trials: 'two' is not an integer"),
    (["--seed", "-1"], "argument --seed: must be >= 0"),
    (["--valves", "0"], "argument --valves: must be >= 1"),
    (["--valves", "9"], "scene.valves: must be in 1..4"),
    (["--method", "spline"], "argument --method: invalid choice: 'spline'"),
    (["--bogus"], "unrecognized arguments: --bogus"),
    (["--scene", "no_such_scene"], "unknown valve scene 'no_such_scene'"),
    (["--scene", "{d}/missing.yaml"], "no valve scene file at {d}/missing.yaml"),
    (["--scene", "{d}/unknown_key.yaml"], "colour"),
    (["--scene", "{d}/wrong_type.yaml"], "wrong_type.yaml is not a valid valve scene"),
    (["--scene", "{d}/nan.yaml"], "nan.yaml: field turn_deg is not a finite number"),
    (["--scene", "{d}/inf_valve.yaml"], "field local.valves[1].xyz[1] is not a finite number"),
    (["--scene", "{d}/negative_size.yaml"], "local.block_size must be 3 positive numbers"),
    (["--scene", "{d}/syntax.yaml"], "syntax.yaml is not a valid valve scene"),
    (
        ["--scene", "{d}/negative_handle.yaml"],
        "negative_handle.yaml: valve: ValveParams.handle_length",
    ),
    (["--local-robot", "ur5"], "unknown robot 'ur5'; shipped robots: ['arm6', 'panda']"),
    (["--remote-robot", "{d}/unknown_key.yaml"], "unknown_key.yaml is not a valid robot config"),
    (["--remote-robot", "arm6", "--remote", "lcm", "--fake-driver"], "only a Panda can be there"),
    (["--out", "{d}/a_file"], "--out {d}/a_file exists and is not a folder"),
    (["--out", "{d}/full"], "--out {d}/full exists and is not empty"),
    (["--from-manifest", "{d}/missing.json"], "no manifest file at {d}/missing.json"),
    (["--from-manifest", "{d}/notjson.json"], "notjson.json is not a readable manifest"),
    (["--from-manifest", "{d}/good.yaml"], "good.yaml is not a readable manifest"),
    (["--from-manifest", "{d}/toy.json"], "is a manifest of 'drake-teleop toy2d', not of valve"),
    (["--from-manifest", "{d}/extra_option.json"], "experiment_yaml: warp_speed: unknown field"),
    (["--from-manifest", "{d}/no_trials.json"], "config.scene_yaml / config.trials unreadable"),
    (["--remote", "lcm"], "valve on a robot over LCM needs --fake-driver"),
    (["--fake-driver"], "interfaces.fake_driver: needs a side over LCM"),
    (["--remote", "lcm", "--fake-driver", "--lcm-url", "memq://"], "lcm_url is for a driver"),
    *ROBOT_ROWS,
]


@pytest.mark.parametrize("args, fragment", VALVE, ids=[" ".join(a) for a, _ in VALVE])
def test_valve_bad_input(scenes, capsys, args, fragment):
    args = [a.format(d=scenes) for a in args]
    out = [] if "--out" in args else ["--out", str(scenes / "never")]
    _check(capsys, ["valve", *args, *out], fragment.format(d=scenes), scenes / "never")
    assert (scenes / "full" / "mine.txt").read_text() == "keep"


TOY2D = [
    (["--ns", "0"], "argument --ns: must be >= 1, got 0"),
    (["--ns", "1", "x"], "argument --ns: 'x' is not an integer"),
    (["--max-seconds", "0"], "argument --max-seconds: must be > 0"),
    (["--max-seconds", "nan"], "argument --max-seconds: 'nan' is not a finite number"),
    (["--max-seconds", "inf"], "argument --max-seconds: 'inf' is not a finite number"),
    (["--repeats", "0"], "argument --repeats: must be >= 1"),
    (["--seed", "-3"], "argument --seed: must be >= 0"),
    (["--coupling-layers", "0"], "argument --coupling-layers: must be >= 1"),
    (["--hidden-units", "-1"], "argument --hidden-units: must be >= 1"),
    (["--methods", "spline"], "argument --methods: invalid choice: 'spline'"),
    (["--out", "{d}/a_file"], "--out {d}/a_file exists and is not a folder"),
    (["--out", "{d}/full"], "--out {d}/full exists and is not empty"),
]


@pytest.mark.parametrize("args, fragment", TOY2D, ids=[" ".join(a) for a, _ in TOY2D])
def test_toy2d_bad_input(files, capsys, args, fragment):
    args = [a.format(d=files) for a in args]
    out = [] if "--out" in args else ["--out", str(files / "never")]
    _check(capsys, ["toy2d", *args, *out], fragment.format(d=files), files / "never")


BENCH = [
    (["--ns", "0"], "argument --ns: must be >= 1"),
    (["--repeats", "many"], "argument --repeats: 'many' is not an integer"),
    (["--train-repeats", "0"], "argument --train-repeats: must be >= 1"),
]


@pytest.mark.parametrize("args, fragment", BENCH, ids=[" ".join(a) for a, _ in BENCH])
def test_bench_bad_input(capsys, args, fragment):
    _check(capsys, ["bench", *args], fragment)


FAKE_DRIVER = [
    (["--duration", "0"], "argument --duration: must be > 0"),
    (["--duration", "nan"], "--duration: 'nan' is not a finite number"),
    (["--expire-sec", "-1"], "argument --expire-sec: must be > 0"),
    (["--expire-sec", "nan"], "--expire-sec: 'nan' is not a finite number"),
    (["--side", "middle"], "argument --side: invalid choice: 'middle'"),
    (["--config", "{d}/missing.yaml"], "no bilateral config file at"),
    (["--config", "{d}/unknown_key.yaml"], "time_stepp"),
    (["--config", "{d}/nan.yaml"], "field log_period is not a finite number"),
    (["--config", "{d}/negative_box.yaml"], "needs 3 positive sizes"),
    (["--config", "{d}/usb.yaml"], "local.interface.kind must be one of"),
]


@pytest.mark.parametrize("args, fragment", FAKE_DRIVER, ids=[" ".join(a) for a, _ in FAKE_DRIVER])
def test_fake_panda_driver_bad_input(files, capsys, args, fragment):
    _check(capsys, ["fake-panda-driver", *[a.format(d=files) for a in args]], fragment)


INTERACTIVE = [
    (["--duration", "0"], "--duration must be a positive number of seconds, got 0"),
    (["--duration", "nan"], "--duration must be a positive number of seconds, got nan"),
    (["--fps", "0"], "--fps must be in 1..64, got 0"),
    (["--fps", "nan"], "--fps must be in 1..64, got nan"),
    (["--port", "80"], "--port must be 0 or in 1024..65535, got 80"),
    (["--port", "http"], "argument --port: invalid int value: 'http'"),
    (["--method", "all"], "argument --method: invalid choice: 'all'"),
    (["--scene", "no_such_scene"], "unknown valve scene 'no_such_scene'"),
    (["--scene", "{d}/nan.yaml"], "nan.yaml: field turn_deg is not a finite number"),
    (["--out", "{d}/full"], "--out {d}/full exists and is not empty"),
]


@pytest.mark.parametrize("args, fragment", INTERACTIVE, ids=[" ".join(a) for a, _ in INTERACTIVE])
def test_interactive_bad_input(scenes, capsys, args, fragment):
    args = [a.format(d=scenes) for a in args]
    out = [] if "--out" in args else ["--out", str(scenes / "never")]
    _check(capsys, ["interactive", *args, *out], fragment.format(d=scenes), scenes / "never")


CACHE = [
    (["purge"], "argument action: invalid choice: 'purge'"),
    (["list", "--dir", "{d}/a_file"], "--dir {d}/a_file is not a folder"),
    (["clear", "--dir", "{d}"], "Not asked (stdin is not a terminal): pass --yes"),
]


@pytest.mark.parametrize("args, fragment", CACHE, ids=[" ".join(a) for a, _ in CACHE])
def test_cache_bad_input(files, capsys, monkeypatch, args, fragment):
    (files / "flow_0123456789abcdef_01234567.npz").write_bytes(b"entry")
    monkeypatch.setattr("sys.stdin.isatty", lambda: False)
    _check(capsys, ["cache", *[a.format(d=files) for a in args]], fragment.format(d=files))
    assert (files / "flow_0123456789abcdef_01234567.npz").exists()


def test_the_library_raises_the_same_errors(files):
    # load_mapping, used by every entry point, names the file and the field.
    with pytest.raises(MappingFileError, match=r"report_field.npz: fit_report field"):
        load_mapping(files / "report_field.npz")
    with pytest.raises(MappingFileError, match="fit_report must be a mapping"):
        load_mapping(files / "report_str.npz")


def test_pose_vectors_normalise_near_unit_quaternions_and_reject_others():
    from drake_teleop.operators.scripted_config import pose_vector

    v = pose_vector([0.1, 0.2, 0.3, 1 + 8e-5, 0.0, 0.0, 0.0])
    assert np.linalg.norm(v[3:]) == pytest.approx(1.0, abs=1e-15)
    assert v[:3].tolist() == [0.1, 0.2, 0.3]
    with pytest.raises(ValueError, match="not 1 within 0.0001"):
        pose_vector([0.0, 0.0, 0.0, 1.001, 0.0, 0.0, 0.0])
