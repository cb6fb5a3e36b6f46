"""The safety layer: the remote reference's engage ramp, speed and acceleration limits and
stale hold; a guard against faulty mapping outputs; and (in :mod:`torque_guard`, re-exported
here) a torque-rate limit with joint-limit walls. Each is a small LeafSystem with its state
in the context.

Every limit here is exact pass-through while it does not bind (the input's own floats,
not ``x + (u - x)``), so a layer whose limits never bind leaves a simulation unchanged.
"""

import numpy as np
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem, ValueProducer

# The layer's joint-space part, re-exported here with the rest of the layer.
from drake_teleop.mappings import quaternion as quat

#: Modes of :class:`ReferenceSafety`.
TRACKING, ENGAGING, HOLDING = 0.0, 1.0, 2.0

_RefState = namedview(
    "ReferenceSafetyState",
    [
        "mode",
        "px",
        "py",
        "pz",
        "qw",
        "qx",
        "qy",
        "qz",
        "wx",
        "wy",
        "wz",
        "vx",
        "vy",
        "vz",
        "limited",
    ],
)


def _rotvec(q_to, q_from) -> np.ndarray:
    """Rotation vector (angle times axis, world frame) taking ``q_from`` to ``q_to``."""
    e = quat.multiply(q_to, quat.conjugate(q_from))
    if e[0] < 0.0:
        e = -e
    n = float(np.linalg.norm(e[1:]))
    if n < 1e-15:
        return 2.0 * e[1:]
    return (2.0 * np.arctan2(n, e[0]) / n) * e[1:]


def _exp(r) -> np.ndarray:
    a = float(np.linalg.norm(r))
    if a < 1e-15:
        return np.array([1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]])
    return np.r_[np.cos(0.5 * a), np.sin(0.5 * a) * np.asarray(r) / a]


def _limit(step, v_prev, period, v_max, a_max):
    """The per-sample velocity ``step / period`` limited in norm to ``v_max`` and in change
    from ``v_prev`` to ``a_max period``; ``None`` when no limit binds."""
    v = step / period
    dv = v - v_prev
    if np.linalg.norm(v) <= v_max and np.linalg.norm(dv) <= a_max * period:
        return None
    n = np.linalg.norm(v)
    if n > v_max:
        v = v * (v_max / n)
    dv = v - v_prev
    n = np.linalg.norm(dv)
    if n > a_max * period:
        v = v_prev + dv * (a_max * period / n)
    n = np.linalg.norm(v)
    if n > v_max:
        v = v * (v_max / n)
    return v


class ReferenceSafety(LeafSystem):
    """The remote reference's engage ramp, speed/acceleration limiter and stale hold.

    Per sample period ``T`` (the 100 Hz holds'), the reference may move at most
    ``max_speed T`` (linear) and ``max_angular_speed T`` (rotation angle) from the
    previous sample's output, and its per-sample velocity may change by at most
    ``max_acceleration T`` (and the angular analog): the paper's bounded-velocity
    constraint, enforced on the signal the controller tracks. Three modes:

    * ``ENGAGING`` (at start, and on resume after a stale period): the same limiter with
      ``engage_speed`` / ``engage_angular_speed``, starting from the remote robot's
      measured pose, so the first command never jumps; it hands over to ``TRACKING``
      once its output is within the engage tolerances of the reference.
    * ``TRACKING``: the limiter with the tracking limits.
    * ``HOLDING``: the reference's newest packet is older than ``stale_timeout`` (a
      lost link): the output is the robot's measured pose latched at that moment, with
      zero velocity; the impedance controller (gravity compensated) holds it there.

    Modes and the committed output (pose and per-sample velocity) change at the periodic
    events; between them the output is a function of the reference input and that
    state (direct feedthrough, pass-through while no limit binds).

    .. pydrake_system::

        name: ReferenceSafety
        input_ports:
        - reference_pose
        - reference_velocity
        - reference_age
        - ee_pose
        output_ports:
        - desired_pose
        - desired_velocity
        - mode

    Ports:
        reference_pose (7), reference_velocity (6): the received reference.
        reference_age (1): seconds since its newest packet arrived.
        ee_pose (7): the robot's measured pose (engage start, stale latch).
        desired_pose (7), desired_velocity (6): for the controller.
        mode (1): ``TRACKING`` 0, ``ENGAGING`` 1, ``HOLDING`` 2.

    Args:
        period: ``T`` (s).
        max_speed, max_angular_speed, max_acceleration, max_angular_acceleration: limits.
        engage: ramp at start and resume (else start tracking at once).
        engage_speed, engage_angular_speed, engage_tolerance, engage_angular_tolerance:
            the ramp.
        stale_timeout: seconds without a newer packet before holding.
    """

    def __init__(
        self,
        period: float,
        *,
        max_speed: float,
        max_angular_speed: float,
        max_acceleration: float,
        max_angular_acceleration: float,
        engage: bool,
        engage_speed: float,
        engage_angular_speed: float,
        engage_tolerance: float,
        engage_angular_tolerance: float,
        stale_timeout: float,
    ):
        super().__init__()
        self._T = float(period)
        self._v, self._w = float(max_speed), float(max_angular_speed)
        self._a, self._alpha = float(max_acceleration), float(max_angular_acceleration)
        self._engage = bool(engage)
        self._ve, self._we = float(engage_speed), float(engage_angular_speed)
        self._tol, self._atol = float(engage_tolerance), float(engage_angular_tolerance)
        self._timeout = float(stale_timeout)
        self._pose_in = self.DeclareVectorInputPort("reference_pose", 7)
        self._vel_in = self.DeclareVectorInputPort("reference_velocity", 6)
        self._age_in = self.DeclareVectorInputPort("reference_age", 1)
        self._ee_in = self.DeclareVectorInputPort("ee_pose", 7)
        x0 = np.zeros(len(_RefState._fields))
        x0[4] = 1.0
        self._x = self.DeclareDiscreteState(x0)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, 0.0, self._update)
        deps = {
            self._pose_in.ticket(),
            self._vel_in.ticket(),
            self.discrete_state_ticket(self._x),
        }
        # [pose (7), velocity (6), limited (1)]: computed once per step and shared by the
        # two outputs and the periodic update (it runs at 1 kHz on the remote side).
        self._out = self.DeclareCacheEntry(
            description="limited reference",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(14)), calc=self._calc_output
            ),
            prerequisites_of_calc=deps,
        )
        out = {self._out.ticket()}
        self.DeclareVectorOutputPort(
            "desired_pose", BasicVector(7), self._calc_pose, prerequisites_of_calc=out
        )
        self.DeclareVectorOutputPort(
            "desired_velocity", BasicVector(6), self._calc_velocity, prerequisites_of_calc=out
        )
        self.DeclareVectorOutputPort(
            "mode",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, self._state(c).mode),
            prerequisites_of_calc={self.discrete_state_ticket(self._x)},
        )

    def _state(self, context):
        return _RefState(context.get_discrete_state(self._x).get_value())

    def mode(self, context) -> float:
        return float(self._state(context).mode)

    def limited_samples(self, context) -> int:
        """How many samples so far had a limit bind (outside ``HOLDING``)."""
        return int(self._state(context).limited)

    def _output(self, context):
        """``(pose (7), velocity (6), limited)`` for the current input and state."""
        s = self._state(context)
        x = np.asarray(s[:])
        p0, q0, w0, v0 = x[1:4], x[4:8], x[8:11], x[11:14]
        if s.mode == HOLDING:
            return np.r_[p0, q0], np.zeros(6), False
        u = self._pose_in.Eval(context)
        uv = self._vel_in.Eval(context)
        engaging = s.mode == ENGAGING
        v_max, w_max = (self._ve, self._we) if engaging else (self._v, self._w)
        v = _limit(u[:3] - p0, v0, self._T, v_max, self._a)
        w = _limit(_rotvec(u[3:], q0), w0, self._T, w_max, self._alpha)
        if v is None and w is None:
            return u, uv, False
        pose, vel = np.array(u), np.array(uv)
        if v is not None:
            pose[:3] = p0 + v * self._T
            vel[3:] = v
        if w is not None:
            pose[3:] = quat.multiply(_exp(w * self._T), q0)
            pose[3:] /= np.linalg.norm(pose[3:])
            vel[:3] = w
        return pose, vel, True

    def _calc_output(self, context, value) -> None:
        pose, vel, limited = self._output(context)
        x = value.get_mutable_value()
        x[:7] = pose
        x[7:13] = vel
        x[13] = 1.0 if limited else 0.0

    def _calc_pose(self, context, output) -> None:
        output.SetFromVector(self._out.Eval(context)[:7])

    def _calc_velocity(self, context, output) -> None:
        output.SetFromVector(self._out.Eval(context)[7:13])

    def _initialize(self, context, discrete_state) -> EventStatus:
        x = discrete_state.get_mutable_vector(self._x).get_mutable_value()
        ee = self._ee_in.Eval(context)
        x[:] = 0.0
        x[0] = ENGAGING if self._engage else TRACKING
        x[1:8] = ee
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state) -> EventStatus:
        s = self._state(context)
        x = discrete_state.get_mutable_vector(self._x).get_mutable_value()
        stale = self._age_in.Eval(context)[0] > self._timeout
        if s.mode == HOLDING:
            if not stale:
                x[0] = ENGAGING if self._engage else TRACKING
            return EventStatus.Succeeded()
        if stale:
            x[0] = HOLDING
            x[1:8] = self._ee_in.Eval(context)
            x[8:14] = 0.0
            return EventStatus.Succeeded()
        cached = self._out.Eval(context)
        pose, limited = cached[:7].copy(), bool(cached[13])
        x[8:11] = _rotvec(pose[3:], x[4:8]) / self._T
        x[11:14] = (pose[:3] - x[1:4]) / self._T
        x[1:8] = pose
        x[14] += 1.0 if limited else 0.0
        if s.mode == ENGAGING:
            u = self._pose_in.Eval(context)
            if (
                np.linalg.norm(u[:3] - pose[:3]) <= self._tol
                and np.linalg.norm(_rotvec(u[3:], pose[3:])) <= self._atol
            ):
                x[0] = TRACKING
        return EventStatus.Succeeded()


class MappingFaultGuard(LeafSystem):
    """Keeps a faulty mapping output (non-finite: a raised evaluation comes out of
    :class:`PoseMappingSystem` as NaN) from reaching a controller.

    The output is the input while it is finite, else the last finite input seen at a
    periodic event (the 100 Hz samples). Each faulty sample is counted; the longest run
    of consecutive faulty samples is kept, so a caller can fail a trial whose mapping
    stays faulty too long.

    .. pydrake_system::

        name: MappingFaultGuard
        input_ports:
        - pose
        - velocity
        output_ports:
        - guarded_pose
        - guarded_velocity

    Ports:
        pose (7), velocity (6): the mapping's outputs.
        guarded_pose (7), guarded_velocity (6): the same, or the last valid ones.

    Args:
        period: the sample period (s).
    """

    def __init__(self, period: float):
        super().__init__()
        self._T = float(period)
        self._pose_in = self.DeclareVectorInputPort("pose", 7)
        self._vel_in = self.DeclareVectorInputPort("velocity", 6)
        # [last valid pose (7), velocity (6), faults, current run, longest run]
        self._x = self.DeclareDiscreteState(16)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclarePeriodicDiscreteUpdateEvent(self._T, 0.0, self._update)
        self.DeclareVectorOutputPort("guarded_pose", BasicVector(7), self._calc_pose)
        self.DeclareVectorOutputPort("guarded_velocity", BasicVector(6), self._calc_velocity)

    def _last(self, context) -> np.ndarray:
        return context.get_discrete_state(self._x).get_value()

    def faults(self, context) -> int:
        return int(self._last(context)[13])

    def longest_fault_s(self, context) -> float:
        """The longest run of consecutive faulty samples so far, in seconds."""
        return float(self._last(context)[15]) * self._T

    def _inputs(self, context):
        return self._pose_in.Eval(context), self._vel_in.Eval(context)

    def _calc_pose(self, context, output) -> None:
        pose, vel = self._inputs(context)
        ok = np.isfinite(pose).all() and np.isfinite(vel).all()
        output.SetFromVector(pose if ok else self._last(context)[:7])

    def _calc_velocity(self, context, output) -> None:
        pose, vel = self._inputs(context)
        ok = np.isfinite(pose).all() and np.isfinite(vel).all()
        output.SetFromVector(vel if ok else self._last(context)[7:13])

    def _update(self, context, discrete_state) -> EventStatus:
        x = discrete_state.get_mutable_vector(self._x).get_mutable_value()
        pose, vel = self._inputs(context)
        if np.isfinite(pose).all() and np.isfinite(vel).all():
            x[:7], x[7:13], x[14] = pose, vel, 0.0
        else:
            x[13] += 1.0
            x[14] += 1.0
            x[15] = max(x[15], x[14])
        return EventStatus.Succeeded()


__all__ = [
    "ENGAGING",
    "HOLDING",
    "TRACKING",
    "MappingFaultGuard",
    "ReferenceSafety",
]
