"""The link layer in the loop: one-valve trials under an outage and a delay, the ideal
channel against the diagram without the layer, start-up far from the reference, a
faulty mapping, and the command-line options' errors."""

import copy

import numpy as np
import pytest

from drake_teleop.cli import main as cli
from drake_teleop.link.link_config import (
    ChannelConfig,
    FeedbackConfig,
    SafetyConfig,
)
from drake_teleop.studies.reliability import (
    OUTAGE,
    startup_run,
)
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.experiment_config import (
    LinkConfig,
    SceneChoiceConfig,
    ValveExperimentConfig,
)
from drake_teleop.tasks.valve.trial import run_trial


@pytest.fixture(scope="module")
def valve_setup():
    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    mapping, info = valve_fits.fit_mapping("iterative", valve_trials.perturb_scene(scene, trial))
    return scene, trial, mapping, info


def _trial(valve_setup, mapping=None, t_max=None, **link):
    scene, trial, fitted, info = valve_setup
    config = ValveExperimentConfig(scene=SceneChoiceConfig(valves=1), link=LinkConfig(**link))
    return run_trial(
        scene, "iterative", trial, config, mapping=mapping or fitted, fit_info=info, t_max=t_max
    )


@pytest.mark.slow
def test_ideal_channel_reproduces_the_trial_without_the_layer(valve_setup):
    assert ChannelConfig().is_ideal() and FeedbackConfig().mode == "auto"
    m0, _, logs0 = _trial(valve_setup, safety=SafetyConfig(enabled=False))
    m1, _, logs1 = _trial(valve_setup)
    assert set(logs0) == set(logs1)
    for k in logs0:
        np.testing.assert_allclose(logs1[k], logs0[k], rtol=0, atol=1e-12, err_msg=k)
    for k in ("force_mean_n", "force_max_n", "tracking_error_m", "duration_s"):
        assert m1[k] == pytest.approx(m0[k], abs=1e-12)
    assert m1["done"] and m1["all_remote_turned"]
    for ch in m1["channels"].values():
        assert ch["packets_lost"] == 0
        assert ch["largest_gap_s"] == pytest.approx(0.01, abs=1e-9)
    assert m1["mapping_faults"] == 0


@pytest.mark.slow
def test_one_second_outage_mid_turn_holds_the_remote_and_completes(valve_setup):
    m, _, logs = _trial(valve_setup, channel=ChannelConfig(outages=[OUTAGE]))
    assert m["done"] and m["all_remote_turned"], m["remote_valve_angles_deg"]
    t, p = logs["remote_ee_pose_t"], logs["remote_ee_pose"][:, :3]
    during = (t >= OUTAGE.start_s) & (t <= OUTAGE.start_s + OUTAGE.duration_s)
    p0 = p[np.searchsorted(t, OUTAGE.start_s)]
    drift = np.linalg.norm(p[during] - p0, axis=1).max()
    assert drift < 5e-3
    # The valve really was turning then (the outage is mid-turn, not in a pause).
    angle = np.rad2deg(logs["remote_valve0_state"][:, 0])
    assert 10 < angle[np.searchsorted(t, OUTAGE.start_s)] < 80
    for ch in m["channels"].values():
        assert ch["packets_lost"] == 100
        assert ch["largest_gap_s"] >= OUTAGE.duration_s


@pytest.mark.slow
def test_100_ms_delay_with_auto_feedback_completes(valve_setup):
    m, _, logs = _trial(valve_setup, channel=ChannelConfig(delay_s=0.1))
    assert m["done"] and m["all_remote_turned"], m["remote_valve_angles_deg"]
    assert m["failure"] is None and m["mapping_faults"] == 0
    # The remote controller's reference is the mapped local pose of 100 ms (10 log
    # samples) before, not of now.
    _, _, mapping, _ = valve_setup
    ref = logs["remote_reference_pose"][:, :3]
    mapped, _ = mapping.forward(logs["local_ee_pose"][:, :3], logs["local_ee_pose"][:, 3:])
    n = min(len(ref), len(mapped))
    lagged = np.linalg.norm(ref[10:n] - mapped[: n - 10], axis=1)
    now = np.linalg.norm(ref[10:n] - mapped[10:n], axis=1)
    assert lagged.max() < 1.5e-3
    assert now.max() > 5e-3


@pytest.mark.slow
def test_limiter_and_engage_ramp_bound_the_start_up_speed():
    s = SafetyConfig()
    jump = startup_run("none", duration=0.3)
    limiter = startup_run("limiter", duration=1.0)
    engage = startup_run("engage", duration=1.0)
    assert jump["peak_reference_speed_mps"] > 20 * s.max_speed  # 30 cm in one sample
    assert limiter["peak_reference_speed_mps"] == pytest.approx(s.max_speed, rel=0.05)
    assert engage["peak_reference_speed_mps"] == pytest.approx(s.engage_speed, rel=0.05)
    assert engage["max_torque_ratio"] < jump["max_torque_ratio"]


@pytest.mark.slow
def test_a_mapping_that_starts_raising_fails_the_trial(valve_setup):
    _, _, mapping, _ = valve_setup
    faulty = copy.deepcopy(mapping)
    # The pose step behind both forward() and forward_with_velocity() (the system's call).
    good = faulty._forward_pose
    calls = [0]

    def forward_pose(p, q):
        calls[0] += 1
        if calls[0] > 100:  # about 1 s into the trial
            raise RuntimeError("mapping broke")
        return good(p, q)

    faulty._forward_pose = forward_pose
    m, a, logs = _trial(valve_setup, mapping=faulty, t_max=4.0)
    assert m["failure"] is not None and "faulty" in m["failure"]
    assert not m["done"]
    assert m["mapping_faults"] >= 50
    assert m["longest_mapping_fault_s"] > 0.5
    ref = logs["remote_reference_pose"]
    assert np.isfinite(ref).all()
    # The sim stopped soon after the limit, not at t_max.
    assert logs["remote_ee_pose_t"][-1] < 3.5


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        # The valve command names the config path too (link.channel.loss: ... (--loss)).
        (["--loss", "1.5"], "must be in [0, 1), got 1.5"),
        (["--delay-ms", "-5"], "must be a finite number >= 0, got -"),
        (["--outage", "3"], "--outage must be START_S:DURATION_S"),
        (["--outage", "3:-1"], "--outage needs"),
        (["--feedback", "maybe"], "must be one of"),
        (["--loss", "0.9", "--burst", "3"], "with bursts of 3.0 packets is impossible"),
    ],
)
def test_bad_link_options_are_one_line_errors(argv, message, tmp_path, capsys):
    for command in ("valve", "bilateral"):
        rc = cli.main([command, *argv, "--out", str(tmp_path / command)])
        err = capsys.readouterr().err.strip()
        assert rc == 2
        assert message in err and len(err.splitlines()) == 1
        assert not (tmp_path / command).exists() or not any((tmp_path / command).iterdir())


def test_study_rows_and_report(tmp_path):
    from drake_teleop.studies.reliability import (
        study_rows,
        write_report,
    )

    full, quick = study_rows(quick=False), study_rows(quick=True)
    delays = {(r["feedback"].mode, r["delay_ms"]) for r in full if r["group"] == "delay"}
    for mode in ("full", "auto"):
        assert {d for m, d in delays if m == mode} == {0, 10, 50, 100, 200}
    assert {r["channel"].loss for r in full if r["group"] == "loss"} == {0.1, 0.3}
    assert [r["channel"].outages for r in full if r["group"] == "outage"] == [[OUTAGE]]
    assert len(quick) == 6
    row = {
        "label": "1 s outage at 7 s",
        "group": "outage",
        "done": True,
        "turned": True,
        "valve_deg": 89.4,
        "duration_s": 16.25,
        "force_mean_n": 1.37,
        "force_max_n": 4.56,
        "force_oscillation_n": 0.18,
        "tracking_error_m": 0.0025,
        "mapped_error_m": 0.0028,
        "mapped_error_max_m": 0.0082,
        "channels": {
            "reference": {"packets_lost": 100, "packets_sent": 1675, "largest_gap_s": 1.01}
        },
        "outage_drift_m": 6e-5,
    }
    startup = {
        "mode": "engage",
        "peak_reference_speed_mps": 0.1,
        "speed_limit_mps": 0.1,
        "peak_remote_speed_mps": 0.14,
        "max_torque_ratio": 0.26,
        "final_distance_m": 0.0,
    }
    results = {
        "command": "drake-teleop reliability",
        "date_utc": "today",
        "machine": {
            "platform": "p",
            "cpus": 2,
            "load_avg_1min_start": 1.0,
            "load_avg_1min_end": 2.0,
        },
        "total_wall_s": 60.0,
        "valve": [row],
        "startup": [startup],
    }
    text = write_report(tmp_path / "R.md", results).read_text()
    assert "| 1 s outage at 7 s | yes | 89.4 | 16.25 | 1.37 / 4.56 |" in text
    assert "| 100 / 1675 | 1010 |" in text
    assert "remote drift during the outage 0.06 mm; task completed" in text
    assert "| engage ramp (default) | 0.100 |" in text
