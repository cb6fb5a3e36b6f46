"""The options of the deviations studies: reference rate, evaluation latency, the camera
operator, per-phase force; and their one-line errors."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from drake_teleop.cli import main as cli
from drake_teleop.link.reference_hold import LatentReferenceHold
from drake_teleop.mappings import DirectMapping
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.config_checks import validate_config
from drake_teleop.tasks.valve.experiment_config import (
    OperatorConfig,
    SceneChoiceConfig,
    ValveExperimentConfig,
    apply_options,
)
from drake_teleop.tasks.valve.run_options import (
    RunConfig,
    check_reference_rate,
    parse_eval_latency,
)
from drake_teleop.tasks.valve.trial import run_trial
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.demo import demo_script
from drake_teleop.teleop.handles import logs_to_dict


class _Ramp(LeafSystem):
    """pose = [t, 2t, 0, 1, 0, 0, 0], velocity = [0, 0, 0, t, 0, 0]: the time is readable."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("pose", BasicVector(7), self._pose)
        self.DeclareVectorOutputPort("velocity", BasicVector(6), self._vel)

    def _pose(self, context, out):
        t = context.get_time()
        out.SetFromVector([t, 2 * t, 0.0, 1.0, 0.0, 0.0, 0.0])

    def _vel(self, context, out):
        out.SetFromVector([0.0, 0.0, 0.0, context.get_time(), 0.0, 0.0])


def _held_times(period, latency, t_end=0.1):
    """Simulates a hold behind a ramp; returns (log times, held input times)."""
    builder = DiagramBuilder()
    ramp = builder.AddSystem(_Ramp())
    hold = builder.AddSystem(LatentReferenceHold(period, 1e-3, latency=latency))
    for what in ("pose", "velocity"):
        builder.Connect(ramp.GetOutputPort(what), hold.GetInputPort(what))
    log = LogVectorOutput(hold.GetOutputPort("pose"), builder, 1e-3)
    vlog = LogVectorOutput(hold.GetOutputPort("velocity"), builder, 1e-3)
    sim = Simulator(builder.Build())
    ctx = sim.get_mutable_context()
    hold.initialize(hold.GetMyMutableContextFromRoot(ctx))
    sim.AdvanceTo(t_end)
    data = log.FindLog(ctx).data()
    # Pose and velocity come from the same evaluation.
    np.testing.assert_allclose(vlog.FindLog(ctx).data()[3], data[0])
    np.testing.assert_allclose(data[1], 2 * data[0])
    return log.FindLog(ctx).sample_times(), data[0]


#: A logger's sample at t shows the discrete state before the updates at t.
TICK = 1e-3


def test_latent_hold_publishes_each_evaluation_latency_after_it_started():
    t, held = _held_times(period=0.01, latency=0.004)
    # Evaluations start every 10 ms (0, 10, 20, ... ms) and arrive 4 ms later.
    for ti, hi in zip(t, held, strict=True):
        k = np.floor((ti - TICK - 0.004 + 1e-9) / 0.01)
        expected = 0.0 if k < 0 else 0.01 * k
        assert hi == pytest.approx(expected, abs=1e-9), (ti, hi)


def test_latent_hold_rate_drops_to_one_over_the_latency_when_that_is_longer():
    t, held = _held_times(period=0.01, latency=0.025, t_end=0.2)
    # Evaluations at 0, 25, 50, ... ms, each arriving 25 ms after it started.
    assert sorted(set(np.round(held, 6))) == pytest.approx([0.025 * k for k in range(7)])
    late = t - TICK >= 0.025
    expected = 0.025 * (np.floor((t[late] - TICK) / 0.025 + 1e-9) - 1)
    np.testing.assert_allclose(held[late], expected)


def test_zero_latency_hold_is_a_zero_order_hold():
    t, held = _held_times(period=0.01, latency=0.0)
    np.testing.assert_allclose(held, 0.01 * np.floor(np.maximum(t - TICK, 0) / 0.01 + 1e-9))


def _identity_run(safety=False, **config_kw):
    # Without the link layer (channel, reference safety) by default, so that the
    # controller tracks the held reference itself.
    config = BilateralTeleopConfig(log_period=1e-3, **config_kw)
    config.safety.enabled = safety
    handles = MakeBilateralTeleopDiagram(
        config, DirectMapping.identity(3), script=demo_script(config, cycles=1)
    )
    sim = handles.create_simulator()
    sim.AdvanceTo(0.15)
    return logs_to_dict(handles, sim.get_context())


def test_1000_hz_reference_changes_every_tick_and_eval_latency_delays_it():
    logs = _identity_run(reference_period=1e-3)
    ref = logs["remote_reference_pose"][:, 0]
    moving = logs["remote_reference_pose_t"] > 0.05  # the hand is under way
    assert np.all(np.abs(np.diff(ref[moving])) > 0)

    # A plain 50 Hz hold: the reference at t is the local pose (identity map) sampled at
    # the last multiple of 20 ms; Drake's logger shows that sample one tick later.
    def sampled(logs, lag):
        t, ref = logs["remote_reference_pose_t"], logs["remote_reference_pose"][:, :3]
        local = logs["local_ee_pose"][:, :3]
        idx = np.flatnonzero((t > 0.06) & (t < 0.14))
        start = 0.02 * np.floor((t[idx] - TICK) / 0.02 + 1e-9) - lag
        j = np.rint((start + TICK) / 1e-3).astype(int)
        return ref[idx], local[j], t, ref

    ref, expected, _, _ = sampled(_identity_run(reference_period=0.02), lag=0.0)
    np.testing.assert_allclose(ref, expected, atol=1e-12)
    # 20 ms of evaluation time at 100 Hz: an evaluation every 20 ms whose result arrives
    # 20 ms after it started, i.e. the pose one period older than the 50 Hz hold's.
    ref, expected, t, full = sampled(_identity_run(reference_latency_s=0.02), lag=0.02)
    np.testing.assert_allclose(ref, expected, atol=1e-12)
    steps = np.flatnonzero(np.any(np.diff(full, axis=0) != 0, axis=1)) + 1
    assert np.allclose(np.diff(t[steps[steps > 20]]), 0.02)


def test_eval_latency_takes_effect_through_the_link_layer():
    # With the channel and reference safety on (the default diagram), 40 ms of evaluation
    # time still delays what the remote robot is sent: its reference lags the one of a
    # run without latency.
    plain = _identity_run(safety=True)
    late = _identity_run(safety=True, reference_latency_s=0.04)
    t = plain["remote_reference_pose_t"]
    moving = (t > 0.08) & (t < 0.14)
    x_plain = plain["remote_reference_pose"][moving, 0]
    x_late = late["remote_reference_pose"][moving, 0]
    local = plain["local_ee_pose"][:, 0]
    assert np.abs(x_late - x_plain).max() > 1e-6
    # Both follow the moving local hand (x grows); the late one is behind it.
    direction = np.sign(local[140] - local[60])
    assert direction * (x_plain - x_late).mean() > 0


@pytest.mark.parametrize(
    "args, message",
    [
        (["--reference-rate-hz", "300"], "whole number of 1 ms"),
        (["--reference-rate-hz", "0"], "positive"),
        (["--eval-latency", "soon"], "run.eval_latency: must be none, measured or"),
        (["--eval-latency", "-3"], "(--eval-latency)"),
        (["--operator", "camera", "--perception-scale", "-1"], "(--perception-scale)"),
        (["--local-joint-damping", "-1"], "run.local_joint_damping: must be finite and >= 0"),
        (["--local-posture-stiffness", "nan"], "run.local_posture_stiffness: must be a finite"),
    ],
)
def test_valve_bad_option_values_are_one_line_errors(tmp_path, capsys, args, message):
    rc = cli.main(["valve", "--out", str(tmp_path / "run"), "--trials", "1", *args])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("args", [["--reference-rate-hz", "2000"], ["--eval-latency", "x"]])
def test_bilateral_bad_option_values_are_one_line_errors(tmp_path, capsys, args):
    assert cli.main(["bilateral", "--out", str(tmp_path / "b"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("drake-teleop bilateral: error: --") and "\n" not in err
    assert not (tmp_path / "b").exists()


def test_controller_options_reach_the_run_options():
    default = apply_options(ValveExperimentConfig(), {}).run
    assert (default.local_joint_damping, default.local_posture_stiffness) == (1.0, 2.0)
    options = {"local_joint_damping": 0.3, "local_posture_stiffness": 0.0}
    run = apply_options(ValveExperimentConfig(), options).run
    assert (run.local_joint_damping, run.local_posture_stiffness) == (0.3, 0.0)


def test_contact_approximation_reaches_both_plants():
    import argparse

    from drake_teleop.cli import valve as valve_command
    from drake_teleop.tasks.valve import fits as valve_fits
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trials as valve_trials
    from drake_teleop.tasks.valve.run_options import CONTACT_APPROXIMATIONS
    from drake_teleop.tasks.valve.trial_setup import make_config

    parser = argparse.ArgumentParser()
    valve_command.add_arguments(parser)
    action = next(a for a in parser._actions if a.dest == "contact_approximation")
    assert tuple(action.choices) == CONTACT_APPROXIMATIONS
    args = parser.parse_args(["--contact-approximation", "tamsi"])
    config, _, _ = valve_command.resolve_config(args)
    scene = valve_scene.load_scene("default")
    trial = valve_trials.TrialParams()
    mapping = valve_fits.direct_mapping(scene)
    bilateral, _ = make_config(scene, "direct", mapping, trial, run=config.run)
    handles = MakeBilateralTeleopDiagram(bilateral, mapping)
    for side in ("local", "remote"):
        plant = handles.diagram.GetSubsystemByName(f"{side}_plant")
        assert plant.get_discrete_contact_approximation().name == "kTamsi", side
    with pytest.raises(ValueError, match="run.contact_approximation: must be one of"):
        validate_config(ValveExperimentConfig(run=RunConfig(contact_approximation="pgs")))


def test_option_parsers():
    assert parse_eval_latency("none") == (0.0, False)
    assert parse_eval_latency("measured") == (0.0, True)
    assert parse_eval_latency("5.54") == pytest.approx((0.00554, False))
    assert check_reference_rate(250) == pytest.approx(0.004)
    assert check_reference_rate(1000) == pytest.approx(0.001)
    with pytest.raises(ValueError, match="operator.kind"):
        validate_config(ValveExperimentConfig(operator=OperatorConfig(kind="robot")))


def test_force_by_phase_averages_each_labelled_step():
    from drake_teleop.tasks.valve.arrays import force_by_phase
    from drake_teleop.tasks.valve.script import SubGoal

    goals = [SubGoal(None, False, 1, 0.01, 0.1, 1, 0, 0, lab) for lab in ("pregrasp", "turn")]
    goals.append(SubGoal(None, False, 1, 0.01, 0.1, 1, 0, 0, "turn"))
    t = np.arange(8) * 0.1
    waypoint = np.array([0, 0, 1, 1, 2, 2, 3, 3])
    force = np.zeros((8, 3))
    force[:, 2] = [1, 3, 10, 20, 30, 40, 99, 99]
    out = force_by_phase({"t": t, "waypoint": waypoint, "force": force}, goals, t_end=0.55)
    # Samples at 0.6 s and later are after the end; the two turn steps pool.
    assert out == pytest.approx({"pregrasp": 2.0, "turn": 25.0})


def test_the_camera_operator_looks_at_the_remote_side_from_its_first_move():
    """The start of the camera trial below (its first simulated second or so): the
    operator watches the remote robot and has looked at least once."""
    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    camera = ValveExperimentConfig(
        scene=SceneChoiceConfig(valves=1), operator=OperatorConfig(kind="camera")
    )
    metrics, arrays, _ = run_trial(scene, "direct", trial, camera, t_max=0.2)
    assert not metrics["done"] and metrics["failure"] is None
    cam = metrics["camera"]
    assert cam["watched"] == "remote" and cam["looks"] >= 1 and cam["regrasps"] == 0
    assert len(arrays["t"]) > 10 and np.isfinite(arrays["p_remote"]).all()


@pytest.mark.slow
def test_camera_operator_completes_a_one_valve_direct_trial():
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trials as valve_trials
    from drake_teleop.tasks.valve.trial import run_trial

    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    one_valve = ValveExperimentConfig(scene=SceneChoiceConfig(valves=1))
    ideal, _, _ = run_trial(scene, "direct", trial, one_valve)
    camera = ValveExperimentConfig(
        scene=SceneChoiceConfig(valves=1), operator=OperatorConfig(kind="camera")
    )
    metrics, arrays, _ = run_trial(scene, "direct", trial, camera)
    assert metrics["done"]
    assert metrics["remote_valve_angles_deg"][0] >= 85.0
    cam = metrics["camera"]
    assert cam["watched"] == "remote" and cam["looks"] >= 3
    # Looking, waiting for the video and correcting take time the ideal operator saves.
    assert metrics["duration_s"] > ideal["duration_s"] + 1.0
    # The hand target moves in more segments than the ideal script's single moves:
    # the corrective sub-movements.
    assert cam["corrections"] >= 1
