"""A hold of a mapped reference that takes time to compute.

In the paper the reference poses are "updated at 100 Hz", and its explanation of the NN
method's lower operator force is that the iterative mapping's slower evaluation lowered
that update rate. A :class:`~pydrake.systems.primitives.ZeroOrderHold` samples in
simulated time, so the wall-clock cost of an evaluation cannot show in a simulation.
:class:`LatentReferenceHold` makes it show: a mapped reference becomes available only
``latency`` after its evaluation started, and the next evaluation starts only then.
"""

import time

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

#: Scalars of the hold's discrete state after the held and pending 13-vectors.
_Timing = namedview("_Timing", ["ready_time", "next_start", "pending"])
_N = 13  # [pose (7), spatial velocity (6)]


class LatentReferenceHold(LeafSystem):
    """Holds a mapped pose and velocity whose evaluation takes ``latency`` seconds.

    Checked every ``tick`` (the plant step): at a tick where a pending result is due
    (``t >= ready_time``) it becomes the output; then, if ``t >= next_start``, the inputs
    are evaluated (this is where the upstream mapping runs), the result becomes pending
    with ``ready_time = t + latency`` and ``next_start = t + max(period, latency)``.
    The update rate is therefore ``1 / max(period, latency)`` and every published
    reference is ``latency`` old (rounded up to the next tick). With ``latency = 0`` it
    is a zero-order hold of ``period`` (when ``period`` is a multiple of ``tick``).

    With ``measured=True`` the latency of each evaluation is the wall-clock time the
    input evaluation took (the mapping's forward pose and velocity on this machine).

    .. pydrake_system::

        name: LatentReferenceHold
        input_ports:
        - pose
        - velocity
        output_ports:
        - pose
        - velocity

    Ports:
        pose (7), velocity (6) inputs: the mapping system's ``desired_pose`` and
            ``desired_velocity``.
        pose (7), velocity (6) outputs: the held reference.

    Args:
        period: the reference period (s), e.g. 0.01 for the paper's 100 Hz.
        tick: how often the hold checks (s); the plant step.
        latency: evaluation time (s) when not ``measured``.
        measured: use each evaluation's wall-clock time as its latency.
    """

    def __init__(self, period: float, tick: float, latency: float = 0.0, measured: bool = False):
        super().__init__()
        for name, v in (("period", period), ("tick", tick)):
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a positive number of seconds, got {v!r}")
        if not np.isfinite(latency) or latency < 0:
            raise ValueError(f"latency must be >= 0 s, got {latency!r}")
        self._period, self._tick = float(period), float(tick)
        self._latency, self._measured = float(latency), bool(measured)
        # Times are sums of ticks; a small slack keeps rounding from skipping a tick.
        self._eps = 1e-6 * tick
        self._pose_in = self.DeclareVectorInputPort("pose", 7)
        self._vel_in = self.DeclareVectorInputPort("velocity", 6)
        x0 = np.zeros(2 * _N + 3)
        x0[3] = x0[_N + 3] = 1.0  # identity quaternions, replaced by initialize()
        self._xd = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(tick, 0.0, self._update)
        deps = {self.discrete_state_ticket(self._xd)}
        self.DeclareVectorOutputPort(
            "pose", BasicVector(7), self._calc_pose, prerequisites_of_calc=deps
        )
        self.DeclareVectorOutputPort(
            "velocity", BasicVector(6), self._calc_velocity, prerequisites_of_calc=deps
        )

    @property
    def latency(self) -> float:
        return self._latency

    @property
    def measured(self) -> bool:
        return self._measured

    def initialize(self, context) -> None:
        """Hold the current inputs (instead of zeros) and evaluate again at the next tick."""
        x = context.get_mutable_discrete_state(self._xd).get_mutable_value()
        x[:7] = self._pose_in.Eval(context)
        x[7:_N] = self._vel_in.Eval(context)
        x[_N : 2 * _N] = x[:_N]
        timing = _Timing(x[2 * _N :])
        timing.ready_time = np.inf
        timing.next_start = context.get_time()
        timing.pending = 0.0

    def _update(self, context, discrete_state):
        x = discrete_state.get_mutable_vector(self._xd).get_mutable_value()
        timing = _Timing(x[2 * _N :])
        t = context.get_time()
        if timing.pending and t >= timing.ready_time - self._eps:
            x[:_N] = x[_N : 2 * _N]
            timing.pending = 0.0
        if t >= timing.next_start - self._eps:
            t0 = time.perf_counter()
            pose = self._pose_in.Eval(context)
            vel = self._vel_in.Eval(context)
            latency = time.perf_counter() - t0 if self._measured else self._latency
            x[_N : _N + 7] = pose
            x[_N + 7 : 2 * _N] = vel
            timing.ready_time = t + latency
            timing.next_start = t + max(self._period, latency)
            timing.pending = 1.0
            if t >= timing.ready_time - self._eps:  # no latency: a plain hold
                x[:_N] = x[_N : 2 * _N]
                timing.pending = 0.0
        return EventStatus.Succeeded()

    def _calc_pose(self, context, output) -> None:
        output.SetFromVector(context.get_discrete_state(self._xd).get_value()[:7])

    def _calc_velocity(self, context, output) -> None:
        output.SetFromVector(context.get_discrete_state(self._xd).get_value()[7:_N])
