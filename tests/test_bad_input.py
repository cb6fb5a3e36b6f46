"""Bad input at every entry point: one line naming the option, file or field; exit 2.

One table per command. Each row runs the CLI in-process (``drake_teleop.cli.main``) and
checks the exit status, that stderr is one line holding the expected fragment (and no
traceback), that no output folder was made (the check came before any long work) and,
where the row's folder holds files of the user's, that none of them changed.
"""

import json
import os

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


def _snapshot(d):
    """Every entry under ``d``: a file's bytes, a link's target, a folder's mark."""
    out = {}
    for root, dirs, names in os.walk(d):
        for name in dirs + names:
            p = os.path.join(root, name)
            if os.path.islink(p):
                out[p] = ("link", os.readlink(p))
            elif os.path.isdir(p):
                out[p] = ("folder",)
            else:
                with open(p, "rb") as f:
                    out[p] = ("file", f.read())
    return out


def _unusable_paths(d):
    """Places an output folder cannot be: under a file, a dangling link, under one."""
    os.symlink(d / "nowhere" / "x", d / "dangling")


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
    (d / "robot_dup.yaml").write_text("gripper: none\n" + text)
    assert "\ngripper: panda_hand" in text
    (d / "robot_tab.yaml").write_text(text + "workspace:\n\tx: [0.3, 0.7]\n")


#: Rows for --local-robot / --remote-robot, the same in bilateral and valve.
ROBOT_ROWS = [
    (["--remote-robot", "{d}/robot_nan.yaml"], "robot_nan.yaml: field q_home[0] is not a finite"),
    (["--local-robot", "{d}/robot_type.yaml"], "robot_type.yaml is not a valid robot config"),
    (["--remote-robot", "{d}/robot_workspace.yaml"], "workspace x, y, z must each be [low, high]"),
    (["--remote-robot", "{d}/robot_gain.yaml"], "gains: impedance gain kp must be finite"),
    (["--local-robot", "{d}/robot_frame.yaml"], "flange_frame 'no_such_frame' is not a frame"),
    (["--remote-robot", "{d}/robot_limits.yaml"], "is outside panda_joint1's limits"),
    (["--remote-robot", "{d}/robot_url.yaml"], "model_url must be a package:// or file:// URL"),
    (
        ["--local-robot", "{d}/robot_dup.yaml"],
        "key 'gripper' appears twice in one mapping (lines 1",
    ),
    (["--remote-robot", "{d}/robot_tab.yaml"], "robot_tab.yaml is not a valid robot config: line"),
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
        "dup_key.yaml": "time_step: 0.001\nlog_period: 0.01\ntime_step: 0.002\n",
        "dup_nested.yaml": "remote:\n  joint_damping: 1.0\n  joint_damping: 0.5\n",
        "dup_flow.yaml": "channel: {delay_s: 0.01, delay_s: 0.02}\n",
        "dup_in_list.yaml": "remote:\n  obstacles:\n    - size: [0.1, 0.1, 0.1]\n"
        "      size: [0.2, 0.2, 0.2]\n",
        "tab.yaml": "local:\n\tgain_scale: 0.1\n",
        "empty.yaml": "",
        "nul.yaml": "time_step: 0.001\x00\n",
        "jelly.yaml": "contact_model: jelly\n",
        "soft.yaml": "discrete_contact_approximation: soft\n",
        "negative_damping.yaml": "remote:\n  joint_damping: -1.0\n",
        "negative_nullspace.yaml": "local:\n  nullspace_stiffness: -2.0\n",
        "negative_gripper.yaml": "local:\n  gripper:\n    kd: -5.0\n",
        "no_force_limit.yaml": "remote:\n  gripper:\n    force_limit: 0.0\n",
        "huge_gain.yaml": "remote:\n  gains:\n    kp: 1e309\n",
        "negative_fake_damping.yaml": "fake_driver:\n  damping: [1, 1, 1, -1, 1, 1, 1]\n",
        "short_base.yaml": "local:\n  base:\n    xyz: [0.0, 0.0]\n",
        "short_obstacle_pose.yaml": "remote:\n  obstacles:\n    - size: [0.1, 0.1, 0.1]\n"
        "      pose: {xyz: [0.5, 0.0]}\n",
    }
    for name, text in yamls.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "latin1.yaml").write_bytes(b"time_step: 0.001 # \xe9\n")
    (tmp_path / "a_file").write_text("x")
    _unusable_paths(tmp_path)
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
    (
        ["--config", "{d}/dup_key.yaml"],
        "key 'time_step' appears twice in one mapping (lines 1 and 3)",
    ),
    (
        ["--config", "{d}/dup_nested.yaml"],
        "key 'remote.joint_damping' appears twice in one mapping (lines 2 and 3)",
    ),
    (["--config", "{d}/dup_flow.yaml"], "key 'channel.delay_s' appears twice in one mapping"),
    (["--config", "{d}/dup_in_list.yaml"], "key 'remote.obstacles[0].size' appears twice"),
    (
        ["--config", "{d}/tab.yaml"],
        "tab.yaml is not a valid bilateral config: line 2, column 1: a tab",
    ),
    (["--config", "{d}/empty.yaml"], "empty.yaml is not a valid bilateral config: it is empty"),
    (["--config", "{d}/nul.yaml"], "line 1: character U+0000 is not allowed in YAML"),
    (["--config", "{d}/latin1.yaml"], "latin1.yaml is not a valid bilateral config: not UTF-8"),
    (["--config", "{d}/jelly.yaml"], "contact_model must be one of ['point', 'hydroelastic', "),
    (["--config", "{d}/soft.yaml"], "discrete_contact_approximation must be one of ['sap', "),
    (
        ["--config", "{d}/negative_damping.yaml"],
        "remote.joint_damping must be a finite number >= 0",
    ),
    (["--config", "{d}/negative_nullspace.yaml"], "local.nullspace_stiffness must be a finite"),
    (["--config", "{d}/negative_gripper.yaml"], "local.gripper.kd must be a finite number >= 0"),
    (["--config", "{d}/no_force_limit.yaml"], "remote.gripper.force_limit must be > 0 N, got 0.0"),
    (["--config", "{d}/huge_gain.yaml"], "field remote.gains.kp is not a finite number"),
    (
        ["--config", "{d}/negative_fake_damping.yaml"],
        "fake_driver.damping must be 7 finite numbers",
    ),
    (["--config", "{d}/short_base.yaml"], "local.base: a pose needs 3 finite xyz"),
    (["--config", "{d}/short_obstacle_pose.yaml"], "remote.obstacles[0].pose: a pose needs 3"),
    (["--out", "/proc/self/x"], "--out /proc/self/x: cannot create a folder in /proc/self"),
    (["--out", "{d}/a_file/sub"], "--out {d}/a_file/sub is under {d}/a_file, which is a file"),
    (["--out", "{d}/dangling"], "--out {d}/dangling is a symbolic link to {d}/nowhere/x, which"),
    (
        ["--out", "{d}/dangling/sub"],
        "--out {d}/dangling/sub is under {d}/dangling, a symbolic link",
    ),
    (
        ["--remote", "lcm", "--lcm-url", "bogus://"],
        "remote.interface.lcm_url (--lcm-url): LCM cannot",
    ),
    (["--local", "lcm", "--lcm-url", "udpm://999.1.1.1:1"], "Bad multicast IP address"),
    (["--duration", "1e6"], "--duration 1e+06 is about 1,000,000 simulated s (about 4.1 days"),
    (["--duration", "3601"], "past the limit of 3,600 simulated s (the logs kept in memory"),
    *ROBOT_ROWS,
]


@pytest.mark.parametrize("args, fragment", BILATERAL, ids=[" ".join(a) for a, _ in BILATERAL])
def test_bilateral_bad_input(files, capsys, args, fragment):
    args = [a.format(d=files) for a in args]
    out = [] if "--out" in args else ["--out", str(files / "never")]
    before = _snapshot(files)
    _check(capsys, ["bilateral", *args, *out], fragment.format(d=files), files / "never")
    assert _snapshot(files) == before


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
        "dup_key.yaml": "turn_deg: 45.0\n" + text,
        "tab.yaml": "name: tabbed\nlocal:\n\tblock_size: [0.28, 0.4, 0.28]\n",
        "far_block.yaml": text.replace("block:\n    xyz: [0.59,", "block:\n    xyz: [1e308,"),
        "far_base.yaml": text.replace(
            "remote:\n  base:\n    xyz: [0.0, 0.0,", "remote:\n  base:\n    xyz: [0.0, -500.0,"
        ),
        "dup_exp.yaml": "trials: 1\nseed: 3\ntrials: 2\n",
        "tab_exp.yaml": "run:\n\treference_rate_hz: 100.0\n",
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
    _unusable_paths(tmp_path)
    manifest = {"format": "drake_teleop.common.manifest/1", "command": "valve", "options": {}}
    (tmp_path / "dup.json").write_text(json.dumps(manifest)[:-1] + ', "command": "toy2d"}')
    for name, scene_yaml in (
        ("scene_syntax.json", "name: [x\n"),
        ("scene_dup.json", text + "turn_deg: 1.0\n"),
    ):
        config = {"experiment_yaml": "{}\n", "scene_yaml": scene_yaml, "trials": [{"seed": 1}]}
        (tmp_path / name).write_text(json.dumps({**manifest, "config": config}))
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
    (["--scene", "{d}/dup_key.yaml"], "key 'turn_deg' appears twice in one mapping (lines 1 and"),
    (["--scene", "{d}/tab.yaml"], "tab.yaml is not a valid valve scene: line 3, column 1: a tab"),
    (["--scene", "{d}/far_block.yaml"], "local.block.xyz must lie within 100 m of the origin"),
    (["--scene", "{d}/far_base.yaml"], "remote.base.xyz must lie within 100 m of the origin"),
    (["--config", "{d}/dup_exp.yaml"], "key 'trials' appears twice in one mapping (lines 1 and 3)"),
    (["--config", "{d}/tab_exp.yaml"], "valve experiment config: line 2, column 1: a tab"),
    (["--config", "{d}/missing.yaml"], "no valve experiment config file at {d}/missing.yaml"),
    (["--from-manifest", "{d}/dup.json"], "key 'command' appears twice in one JSON object"),
    (
        ["--from-manifest", "{d}/scene_syntax.json"],
        "config.scene_yaml is not a valid valve scene: line",
    ),
    (["--from-manifest", "{d}/scene_dup.json"], "config.scene_yaml: key 'turn_deg' appears twice"),
    (["--out", "/proc/self/x"], "--out /proc/self/x: cannot create a folder in /proc/self"),
    (["--out", "{d}/a_file/sub"], "--out {d}/a_file/sub is under {d}/a_file, which is a file"),
    (["--out", "{d}/dangling"], "--out {d}/dangling is a symbolic link to {d}/nowhere/x, which"),
    (
        ["--out", "{d}/dangling/sub"],
        "--out {d}/dangling/sub is under {d}/dangling, a symbolic link",
    ),
    (["--out", "{d}/full/mine.txt"], "--out {d}/full/mine.txt exists and is not a folder"),
    (
        ["--method", "direct", "--trials", "1000000000", "--valves", "1"],
        "--trials 1000000000 x 1 method(s) = 1,000,000,000 trial(s) of 1 valve(s) is about "
        "1.4e+10 simulated s",
    ),
    (["--trials", "30000"], "past the limit of 1,000,000 simulated s (about 12 days on one"),
    *ROBOT_ROWS,
]


@pytest.mark.parametrize("args, fragment", VALVE, ids=[" ".join(a) for a, _ in VALVE])
def test_valve_bad_input(scenes, capsys, args, fragment):
    args = [a.format(d=scenes) for a in args]
    out = [] if "--out" in args else ["--out", str(scenes / "never")]
    before = _snapshot(scenes)
    _check(capsys, ["valve", *args, *out], fragment.format(d=scenes), scenes / "never")
    assert (scenes / "full" / "mine.txt").read_text() == "keep"
    assert _snapshot(scenes) == before


#: Output folders that cannot be made, for every command that writes one.
UNUSABLE_OUT = [
    (["--out", "/proc/self/x"], "--out /proc/self/x: cannot create a folder in /proc/self"),
    (["--out", "{d}/a_file/sub"], "--out {d}/a_file/sub is under {d}/a_file, which is a file"),
    (["--out", "{d}/dangling"], "--out {d}/dangling is a symbolic link to {d}/nowhere/x, which"),
    (
        ["--out", "{d}/dangling/sub"],
        "--out {d}/dangling/sub is under {d}/dangling, a symbolic link",
    ),
]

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
    (["--ns", "1000000"], "--ns 1000000 is about 5,000,000 points"),
    (["--ns", "1", "100001"], "past the limit of 500,000 points (N_s = 100,000"),
    (["--repeats", "2000000"], "--repeats 2000000 is about 2,000,000 timed calls per kind"),
    (["--out", "{d}/a_file"], "--out {d}/a_file exists and is not a folder"),
    (["--out", "{d}/full"], "--out {d}/full exists and is not empty"),
    *UNUSABLE_OUT,
]


@pytest.mark.parametrize("args, fragment", TOY2D, ids=[" ".join(a) for a, _ in TOY2D])
def test_toy2d_bad_input(files, capsys, args, fragment):
    args = [a.format(d=files) for a in args]
    out = [] if "--out" in args else ["--out", str(files / "never")]
    before = _snapshot(files)
    _check(capsys, ["toy2d", *args, *out], fragment.format(d=files), files / "never")
    assert _snapshot(files) == before


#: Output folders no command can use; each command that writes gets these rows.
RELIABILITY = [
    (["--out", "{d}/a_file"], "--out {d}/a_file exists and is not a folder"),
    (["--out", "{d}/full"], "--out {d}/full exists and is not empty"),
    *UNUSABLE_OUT,
]


@pytest.mark.parametrize("args, fragment", RELIABILITY, ids=[" ".join(a) for a, _ in RELIABILITY])
def test_reliability_bad_input(files, capsys, args, fragment):
    args = [a.format(d=files) for a in args]
    before = _snapshot(files)
    _check(capsys, ["reliability", "--quick", *args], fragment.format(d=files))
    assert _snapshot(files) == before


BENCH = [
    (["--ns", "0"], "argument --ns: must be >= 1"),
    (["--repeats", "many"], "argument --repeats: 'many' is not an integer"),
    (["--train-repeats", "0"], "argument --train-repeats: must be >= 1"),
    (["--ns", "200000"], "--ns 200000 is about 1,000,000 points"),
    (["--repeats", "2000000"], "past the limit of 1,000,000 timed calls per kind"),
    (["--train-repeats", "5000"], "--train-repeats 5000 is about 5,000 fits per N_s"),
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
    (
        ["--config", "{d}/dup_key.yaml"],
        "key 'time_step' appears twice in one mapping (lines 1 and 3)",
    ),
    (
        ["--config", "{d}/tab.yaml"],
        "tab.yaml is not a valid bilateral config: line 2, column 1: a tab",
    ),
    (["--config", "{d}/jelly.yaml"], "contact_model must be one of ['point', 'hydroelastic', "),
    (["--config", "{d}/soft.yaml"], "discrete_contact_approximation must be one of ['sap', "),
    (
        ["--config", "{d}/negative_damping.yaml"],
        "remote.joint_damping must be a finite number >= 0",
    ),
    (
        ["--config", "{d}/negative_fake_damping.yaml"],
        "fake_driver.damping must be 7 finite numbers",
    ),
    (["--config", "{d}/huge_gain.yaml"], "field remote.gains.kp is not a finite number"),
    (["--lcm-url", "bogus://"], "--lcm-url: LCM cannot open 'bogus://': Error: LCM provider"),
    (["--lcm-url", "udpm://999.1.1.1:1"], "Bad multicast IP address"),
    (["--lcm-url", "nonsense"], "--lcm-url: LCM cannot open 'nonsense'"),
    (["--lcm-url", "file://{d}/nowhere/log?mode=r"], "Failed to open {d}/nowhere/log"),
]


@pytest.mark.parametrize("args, fragment", FAKE_DRIVER, ids=[" ".join(a) for a, _ in FAKE_DRIVER])
def test_fake_panda_driver_bad_input(files, capsys, args, fragment):
    before = _snapshot(files)
    # A row that were accepted would serve for a simulated second, not until Ctrl-C.
    argv = ["fake-panda-driver", "--duration", "1", *[a.format(d=files) for a in args]]
    _check(capsys, argv, fragment.format(d=files))
    assert _snapshot(files) == before


INTERACTIVE = [
    (["--duration", "0"], "--duration must be a positive number of seconds, got 0"),
    (["--duration", "nan"], "--duration must be a positive number of seconds, got nan"),
    (["--fps", "0"], "--fps must be in 1..64, got 0"),
    (["--duration", "1e5"], "--duration 100000 is about 100,000 simulated s (about 27.8 h at"),
    (["--fps", "nan"], "--fps must be in 1..64, got nan"),
    (["--port", "80"], "--port must be 0 or in 1024..65535, got 80"),
    (["--port", "http"], "argument --port: invalid int value: 'http'"),
    (["--method", "all"], "argument --method: invalid choice: 'all'"),
    (["--scene", "no_such_scene"], "unknown valve scene 'no_such_scene'"),
    (["--scene", "{d}/nan.yaml"], "nan.yaml: field turn_deg is not a finite number"),
    (["--out", "{d}/full"], "--out {d}/full exists and is not empty"),
    (["--scene", "{d}/dup_key.yaml"], "key 'turn_deg' appears twice in one mapping (lines 1 and"),
    (["--scene", "{d}/far_block.yaml"], "local.block.xyz must lie within 100 m of the origin"),
    (["--out", "{d}/a_file"], "--out {d}/a_file exists and is not a folder"),
    (["--task", "no_such_task"], "unknown task 'no_such_task'; shipped tasks: ["),
    (["--task", "{d}/missing.yaml"], "no task file at {d}/missing.yaml"),
    (["--task", "valve_large", "--scene", "large"], "--task and --scene both given: give one"),
    (["--task", "pick_place", "--record"], "--record: 'pick_place' is a pick-and-place task; a"),
    *UNUSABLE_OUT,
]


@pytest.mark.parametrize("args, fragment", INTERACTIVE, ids=[" ".join(a) for a, _ in INTERACTIVE])
def test_interactive_bad_input(scenes, capsys, args, fragment):
    args = [a.format(d=scenes) for a in args]
    out = [] if "--out" in args else ["--out", str(scenes / "never")]
    before = _snapshot(scenes)
    _check(capsys, ["interactive", *args, *out], fragment.format(d=scenes), scenes / "never")
    assert _snapshot(scenes) == before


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


#: Things named like cache entries that are folders: ``clear --yes`` deletes nothing.
CACHE_FOLDERS = [
    (["flow_aaaaaaaaaaaaaaaa_01234567.npz"], "flow_aaaaaaaaaaaaaaaa_01234567.npz is named like"),
    ([".flow_x.tmp"], ".flow_x.tmp is named like a cache entry but is not a file"),
    (["flow_a.npz", "flow_b.npz"], "flow_a.npz (and 1 more) is named like a cache entry"),
]


@pytest.mark.parametrize(
    "folders, fragment", CACHE_FOLDERS, ids=[" ".join(f) for f, _ in CACHE_FOLDERS]
)
def test_cache_clear_deletes_nothing_when_an_entry_is_a_folder(tmp_path, capsys, folders, fragment):
    (tmp_path / "flow_0123456789abcdef_01234567.npz").write_bytes(b"entry")
    (tmp_path / ".flow_0123456789abcdef_01234567.npz.1.tmp").write_bytes(b"part")
    for name in folders:
        (tmp_path / name).mkdir()
        (tmp_path / name / "inside.txt").write_text("mine")
    before = _snapshot(tmp_path)
    line = _check(capsys, ["cache", "clear", "--yes", "--dir", str(tmp_path)], fragment)
    assert "nothing was deleted" in line
    assert _snapshot(tmp_path) == before
    # list shows such a folder for what it is, and still lists the real entry.
    assert cli.main(["cache", "list", "--dir", str(tmp_path)]) == 0
    listing = capsys.readouterr().out
    assert "flow_0123456789abcdef_01234567.npz" in listing
    listed = [n for n in folders if n.startswith("flow_")]  # list shows no .tmp files
    assert listing.count("not a file: a folder") == len(listed)


@pytest.fixture
def specs(tmp_path):
    """Sweep specs, good and bad, and folders a sweep cannot write into."""
    good = "name: s\nscene: default\nmethods: [direct]\ntrials: 1\n"
    specs = {
        "good.yaml": good,
        "dup_key.yaml": good + "trials: 2\n",
        "dup_grid.yaml": good
        + "grid:\n  link.channel.delay_s: [0.0]\n  link.channel.delay_s: [0.1]\n",
        "tab.yaml": good + "grid:\n\tmu: [0.4]\n",
        "syntax.yaml": good + "methods: [direct\n",
        "huge.yaml": good.replace("trials: 1", "trials: 1000000000"),
        "no_task.yaml": good.replace("scene: default", "task: no_such_task"),
        "task_and_scene.yaml": good + "task: valve\n",
        "pick_grid.yaml": good.replace("scene: default", "task: peg_in_hole")
        + "grid:\n  link.channel.delay_s: [0.0, 0.1]\n",
        "pick_valves.yaml": good.replace("scene: default", "task: pick_place") + "valves: 1\n",
        "huge_grid.yaml": good.replace("methods: [direct]", "methods: [direct, iterative]")
        + "grid:\n  link.channel.delay_s: [{v}]\n  link.channel.loss: [{v}]\n".format(
            v=", ".join(f"{i / 1000:g}" for i in range(400))
        ),
    }
    for name, text in specs.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "latin1.yaml").write_bytes(good.encode() + b"# \xe9\n")
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "spec.json").write_text("{not json")
    _unusable_paths(tmp_path)
    return tmp_path


SWEEP = [
    (["{d}/dup_key.yaml"], "key 'trials' appears twice in one mapping (lines 4 and 5)"),
    (
        ["{d}/dup_grid.yaml"],
        "key 'grid.link.channel.delay_s' appears twice in one mapping (lines 6",
    ),
    (["{d}/tab.yaml"], "tab.yaml is not a valid sweep spec: line 6, column 1: a tab character"),
    (["{d}/syntax.yaml"], "syntax.yaml is not a valid sweep spec: line 6"),
    (["{d}/latin1.yaml"], "latin1.yaml is not a valid sweep spec: not UTF-8 text"),
    (["{d}/missing.yaml"], "no sweep spec at {d}/missing.yaml"),
    (
        ["{d}/huge.yaml"],
        "1 scene(s) x 1 method(s) x trials 1000000000 = 1,000,000,000 trial(s) of 4 valve(s)",
    ),
    (
        ["{d}/huge_grid.yaml"],
        "x grid (400 link.channel.delay_s x 400 link.channel.loss) x trials 1 = 320,000",
    ),
    (["{d}/no_task.yaml"], "no_task.yaml: task 'no_such_task': unknown task 'no_such_task'"),
    (["{d}/task_and_scene.yaml"], "task_and_scene.yaml: task and scene both given: give one"),
    (
        ["{d}/pick_grid.yaml"],
        "grid: link.channel.delay_s cannot be swept with the pick-and-place task 'peg_in_hole'",
    ),
    (["{d}/pick_valves.yaml"], "valves: 'pick_place' is a pick-and-place task, which turns no"),
    (["{d}/good.yaml", "--out", "{d}/a_file"], "--out {d}/a_file exists and is not a folder"),
    (["{d}/good.yaml", "--out", "{d}/broken"], "{d}/broken/spec.json cannot be read"),
    (["{d}/good.yaml", "--cache-dir", "{d}/a_file"], "--cache-dir {d}/a_file exists and is not"),
    (["{d}/good.yaml", "--cache-dir", "{d}/dangling"], "--cache-dir {d}/dangling is a symbolic"),
    *((["{d}/good.yaml", *args], fragment) for args, fragment in UNUSABLE_OUT),
]


@pytest.mark.parametrize("args, fragment", SWEEP, ids=[" ".join(a) for a, _ in SWEEP])
def test_sweep_bad_input(specs, capsys, args, fragment):
    args = [a.format(d=specs) for a in args]
    out = [] if "--out" in args else ["--out", str(specs / "never")]
    before = _snapshot(specs)
    _check(capsys, ["sweep", *args, *out], fragment.format(d=specs), specs / "never")
    assert _snapshot(specs) == before


def test_a_run_that_raises_leaves_its_manifest_crashed_not_running(tmp_path):
    import argparse

    from drake_teleop.common.manifest import Manifest

    for exc, status in (
        (RuntimeError("Unknown contact_model: 'jelly'"), "crashed"),
        (KeyboardInterrupt(), "interrupted"),
    ):
        manifest = Manifest(tmp_path, "bilateral", argparse.Namespace(duration=1.0))
        manifest.write()
        with pytest.raises(type(exc)), manifest.on_error():
            raise exc
        saved = json.loads((tmp_path / "manifest.json").read_text())
        assert saved["status"] == status and saved["end_time"]
    assert "error" not in saved
    # An ending the run recorded itself is kept.
    manifest = Manifest(tmp_path, "bilateral", argparse.Namespace())
    with pytest.raises(ValueError), manifest.on_error():
        manifest.finish("robot interface error")
        raise ValueError("after the end")
    assert json.loads((tmp_path / "manifest.json").read_text())["status"] == "robot interface error"


def test_the_crashed_manifest_names_the_error(tmp_path):
    import argparse

    from drake_teleop.common.manifest import Manifest

    manifest = Manifest(tmp_path, "bilateral", argparse.Namespace())
    with pytest.raises(RuntimeError), manifest.on_error():
        raise RuntimeError("Unknown contact_model:\n 'jelly'")
    saved = json.loads((tmp_path / "manifest.json").read_text())
    assert saved["error"] == "RuntimeError: Unknown contact_model: 'jelly'"


def test_the_contact_names_checked_are_the_ones_drake_accepts():
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.framework import DiagramBuilder

    from drake_teleop.teleop.bilateral_config import (
        CONTACT_MODELS,
        DISCRETE_CONTACT_APPROXIMATIONS,
    )

    def accepted(**names):
        try:
            AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3, **names), DiagramBuilder())
        except RuntimeError:
            return False
        return True

    assert all(accepted(contact_model=n) for n in CONTACT_MODELS)
    assert all(accepted(discrete_contact_approximation=n) for n in DISCRETE_CONTACT_APPROXIMATIONS)
    assert not accepted(contact_model="jelly")
    assert not accepted(discrete_contact_approximation="soft")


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
