"""ObjectPoseEstimator: rate, latency, noise, seeding."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_teleop.mappings import quaternion as quat
from drake_teleop.refit.pose_estimator import ObjectPoseEstimator
from drake_teleop.refit.pose_estimator_config import ObjectPoseEstimatorConfig

POSE = np.array([0.5, 0.1, 0.3, 1.0, 0.0, 0.0, 0.0])


def _run(config, source, t_end, initial=POSE):
    b = DiagramBuilder()
    est = b.AddSystem(ObjectPoseEstimator(initial, config))
    b.Connect(b.AddSystem(source).get_output_port(), est.get_input_port())
    log = LogVectorOutput(est.get_output_port(), b, 0.001)
    sim = Simulator(b.Build())
    sim.AdvanceTo(t_end)
    lg = log.FindLog(sim.get_context())
    return lg.sample_times(), lg.data().T


def test_estimates_are_sampled_and_delayed():
    # The object moves along x at 1 m/s; without noise the estimate at t is the pose at
    # the newest sample time k / 30 with k / 30 + 0.05 <= t.
    traj = PiecewisePolynomial.FirstOrderHold(
        [0.0, 2.0], np.stack([POSE, POSE + [2.0, 0, 0, 0, 0, 0, 0]], axis=1)
    )
    config = ObjectPoseEstimatorConfig(position_noise_m=0.0, angle_noise_deg=0.0)
    t, x = _run(config, TrajectorySource(traj), 1.0)
    k = np.floor((t - 0.05) * 30.0 + 1e-6)
    expected = np.where(k >= 0, POSE[0] + k / 30.0, POSE[0])  # before: the initial pose
    assert np.abs(x[:, 0] - expected).max() < 1e-9
    # 30 distinct estimates per second.
    assert len(np.unique(np.round(x[t <= 1.0, 0], 9))) == pytest.approx(30, abs=1)


def test_noise_has_the_configured_spread_and_is_seeded():
    config = ObjectPoseEstimatorConfig(seed=3)
    t, x = _run(config, ConstantVectorSource(POSE), 10.0)
    samples = np.unique(x[t >= 0.1], axis=0)  # one row per published sample
    assert len(samples) >= 290
    dp = samples[:, :3] - POSE[:3]
    assert np.allclose(dp.std(axis=0), 0.001, rtol=0.15)
    rotvec = 2.0 * quat.log(quat.multiply(samples[:, 3:], quat.conjugate(POSE[3:])))
    assert np.allclose(np.rad2deg(rotvec).std(axis=0), 0.5, rtol=0.15)
    assert np.allclose(np.linalg.norm(samples[:, 3:], axis=1), 1.0)
    _, same = _run(config, ConstantVectorSource(POSE), 1.0)
    _, other = _run(ObjectPoseEstimatorConfig(seed=4), ConstantVectorSource(POSE), 1.0)
    assert np.array_equal(same, x[: len(same)])
    assert not np.allclose(other[100:], same[100:])


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="rate_hz must be > 0"):
        ObjectPoseEstimator(POSE, ObjectPoseEstimatorConfig(rate_hz=0.0))
    with pytest.raises(ValueError, match="latency_s must be >= 0"):
        ObjectPoseEstimator(POSE, ObjectPoseEstimatorConfig(latency_s=-0.1))
    with pytest.raises(ValueError, match="initial_poses must be N finite 7-vectors"):
        ObjectPoseEstimator(np.zeros(6))
