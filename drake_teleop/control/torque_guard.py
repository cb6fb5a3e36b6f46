"""The torque guard of the safety layer: a joint torque-rate limit and repulsive walls at
the joint limits, between an arm's controller and its plant (the reference-side parts of
the layer are in :mod:`drake_teleop.link.safety`)."""

import numba
import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

#: No arm state (the walls are off): the kernel's unused argument, shared read-only.
_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False


@numba.njit(cache=True)
def _guard_torque(tau, x, n, lo_zone, hi_zone, k, d, tau_max, prev, step, walls, out):
    """:class:`TorqueGuard`'s law on plain arrays, written into ``out``.

    The same floats as the numpy form ``clip(tau + wall, -tau_max, tau_max)`` (all joints
    clipped once any wall acts) then ``clip(., prev - step, prev + step)``.
    """
    for j in range(n):
        out[j] = tau[j]
    if walls:
        acting = False
        for j in range(n):
            if x[j] > hi_zone[j] or x[j] < lo_zone[j]:
                acting = True
        if acting:
            for j in range(n):
                q = x[j]
                if q > hi_zone[j]:
                    t = tau[j] + (-k * (q - hi_zone[j]) - d * x[n + j])
                elif q < lo_zone[j]:
                    t = tau[j] + (-k * (q - lo_zone[j]) - d * x[n + j])
                else:
                    t = tau[j] + 0.0
                out[j] = min(max(t, -tau_max[j]), tau_max[j])
    if np.isfinite(step) and not np.isnan(prev[0]):
        for j in range(n):
            out[j] = min(max(out[j], prev[j] - step), prev[j] + step)


class TorqueGuard(LeafSystem):
    """A joint torque-rate limit and repulsive walls near the joint limits, between an
    arm's controller and its plant.

    ``tau = clip(tau_c + tau_wall, tau_prev -/+ rate dt, -/+ tau_max)`` where ``tau_prev``
    is the previous step's output (discrete state, updated every ``dt``) and, inside a
    zone of width ``margin`` next to a limit ``q_lim``, ``tau_wall = -k (q - (q_lim -/+
    margin)) - d dq`` pushes the joint back (zero outside the zones). While neither acts
    the output is the commanded torque exactly.

    .. pydrake_system::

        name: TorqueGuard
        input_ports:
        - actuation
        - arm_state
        output_ports:
        - guarded_actuation

    Ports:
        actuation (n): the controller's torques.
        arm_state (2n): ``[q, dq]``.
        guarded_actuation (n): for the plant.

    Args:
        dt: the plant's step (s).
        q_lower, q_upper: joint limits (rad).
        tau_max: torque limits (Nm).
        rate_limit: Nm/s (``inf``: none).
        margin, stiffness, damping: the walls.
    """

    def __init__(self, dt, q_lower, q_upper, tau_max, *, rate_limit, margin, stiffness, damping):
        super().__init__()
        self._lo, self._hi = np.asarray(q_lower, float), np.asarray(q_upper, float)
        self._tau_max = np.asarray(tau_max, float)
        n = len(self._tau_max)
        self._n, self._dt = n, float(dt)
        self._step = float(rate_limit) * self._dt
        self._margin, self._k, self._d = float(margin), float(stiffness), float(damping)
        self._tau_in = self.DeclareVectorInputPort("actuation", n)
        self._state_in = self.DeclareVectorInputPort("arm_state", 2 * n)
        # NaN: no previous torque yet (the first step is not rate limited). Not an
        # initialization event: at initialization the controller's reference systems
        # are themselves still uninitialized.
        self._prev = self.DeclareDiscreteState(np.full(n, np.nan))
        # An unrestricted update, like the plant's step: both see the same pre-step
        # context, so this stores the torque the plant applies (from the output cache).
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._dt, 0.0, self._store)
        self._lo_zone, self._hi_zone = self._lo + self._margin, self._hi - self._margin
        self._walls = self._margin > 0 and self._k + self._d > 0
        self._out = self.DeclareVectorOutputPort("guarded_actuation", BasicVector(n), self._calc)

    @property
    def time_step(self) -> float:
        return self._dt

    def law_parameters(self) -> dict:
        """The guard's parameters as the compiled kernel takes them (for
        :class:`~drake_teleop.control.arm_stack.ArmControlStack`): ``lo_zone``,
        ``hi_zone``, ``k``, ``d``, ``tau_max``, ``step`` (the rate limit times ``dt``) and
        ``walls`` (whether the walls can act)."""
        return {
            "lo_zone": self._lo_zone.copy(),
            "hi_zone": self._hi_zone.copy(),
            "k": self._k,
            "d": self._d,
            "tau_max": self._tau_max.copy(),
            "step": self._step,
            "walls": self._walls,
        }

    def _torque(self, context, out: np.ndarray) -> None:
        _guard_torque(
            self._tau_in.Eval(context),
            self._state_in.Eval(context) if self._walls else _EMPTY,
            self._n,
            self._lo_zone,
            self._hi_zone,
            self._k,
            self._d,
            self._tau_max,
            context.get_discrete_state(self._prev).get_value(),
            self._step,
            self._walls,
            out,
        )

    def _calc(self, context, output) -> None:
        # The compiled kernel writes straight into the output (this runs at 1 kHz per arm).
        self._torque(context, output.get_mutable_value())

    def _store(self, context, state) -> EventStatus:
        state.get_mutable_discrete_state(self._prev).SetFromVector(self._out.Eval(context))
        return EventStatus.Succeeded()


__all__ = ["TorqueGuard"]
