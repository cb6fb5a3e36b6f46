"""A camera-like estimate of objects' poses: sampled, delayed and noisy."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_teleop.mappings import quaternion as quat
from drake_teleop.refit.pose_estimator_config import ObjectPoseEstimatorConfig


class ObjectPoseEstimator(LeafSystem):
    """Publishes estimates of ``N`` objects' poses like a camera pipeline.

    .. pydrake_system::

        name: ObjectPoseEstimator
        input_ports:
        - true_poses
        output_ports:
        - estimates

    Ports:
        true_poses (7 N): the simulator's poses ``[p, q wxyz]`` per object (ground truth).
        estimates (7 N): the newest sample whose latency has elapsed: sampled at
            ``rate_hz``, published ``latency_s`` later, with Gaussian position and
            orientation errors (:class:`ObjectPoseEstimatorConfig`).

    Before the first sample is published the output holds ``initial_poses`` (the objects
    were seen there before the run started). The discrete state keeps the samples not yet
    superseded, their times and the sample counter; the noise of sample ``k`` is drawn from
    ``(seed, k)``, so a context's estimates depend only on its own inputs.

    Args:
        initial_poses: ``(N, 7)`` or ``(7 N,)`` poses published until the first sample is.
        config: rate, latency, noise, seed.
    """

    def __init__(self, initial_poses, config: ObjectPoseEstimatorConfig | None = None):
        super().__init__()
        self._config = config or ObjectPoseEstimatorConfig()
        self._config.validate()
        x0 = np.asarray(initial_poses, dtype=float).reshape(-1)
        if x0.size == 0 or x0.size % 7 or not np.isfinite(x0).all():
            raise ValueError(
                f"initial_poses must be N finite 7-vectors, got shape {np.shape(initial_poses)}"
            )
        self._n = x0.size
        period = 1.0 / self._config.rate_hz
        # Samples still needed: those within one latency of now, plus the one before.
        self._slots = int(math.floor(self._config.latency_s / period + 1e-9)) + 2
        # State: [counter, (t_sample, pose (7 N)) x slots], newest slot first.
        width = 1 + self._n
        s0 = np.zeros(1 + self._slots * width)
        for k in range(self._slots):
            s0[1 + k * width] = -np.inf
            s0[2 + k * width : 1 + (k + 1) * width] = x0
        self._width = width
        self._state = self.DeclareDiscreteState(s0)
        self._in = self.DeclareVectorInputPort("true_poses", self._n)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._sample)
        self._out = self.DeclareVectorOutputPort(
            "estimates",
            BasicVector(self._n),
            self._calc,
            prerequisites_of_calc={self.time_ticket(), self.xd_ticket()},
        )

    @property
    def config(self) -> ObjectPoseEstimatorConfig:
        return self._config

    def _noisy(self, x: np.ndarray, k: int) -> np.ndarray:
        c = self._config
        rng = np.random.default_rng([c.seed, k])
        poses = x.reshape(-1, 7).copy()
        n = len(poses)
        poses[:, :3] += rng.normal(0.0, c.position_noise_m, (n, 3))
        rotvec = rng.normal(0.0, math.radians(c.angle_noise_deg), (n, 3))
        # exp(r / 2) is the rotation by the vector r.
        poses[:, 3:] = quat.normalize(quat.multiply(quat.exp(0.5 * rotvec), poses[:, 3:]))
        return poses.reshape(-1)

    def _sample(self, context, discrete_state) -> None:
        s = context.get_discrete_state(self._state).get_value().copy()
        k = int(s[0])
        w = self._width
        slots = s[1:].reshape(self._slots, w)
        slots[1:] = slots[:-1].copy()
        slots[0, 0] = context.get_time()
        slots[0, 1:] = self._noisy(self._in.Eval(context), k)
        s[0] = k + 1
        s[1:] = slots.reshape(-1)
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)

    def _calc(self, context, output) -> None:
        s = context.get_discrete_state(self._state).get_value()
        slots = s[1:].reshape(self._slots, self._width)
        t = context.get_time()
        for row in slots:  # newest first
            if row[0] + self._config.latency_s <= t + 1e-9:
                output.SetFromVector(row[1:])
                return
        output.SetFromVector(slots[-1, 1:])
