"""Delay-aware haptic feedback: how strongly the local robot is coupled to the remote one."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drake_teleop.mappings import quaternion as quat

MODES = ("auto", "full", "none")


def coupling_scale(mode: str, round_trip_s: float, threshold_s: float, stale: bool) -> float:
    """``s`` of :class:`DelayAwareFeedback`: 1 (``full``), 0 (``none``), or for ``auto``
    ``min(1, threshold_s / round_trip_s)``, and 0 while the feedback is stale."""
    if mode == "full":
        return 1.0
    if mode == "none" or stale:
        return 0.0
    return 1.0 if round_trip_s <= threshold_s else threshold_s / round_trip_s


class DelayAwareFeedback(LeafSystem):
    """Scales the local robot's coupling to the (backward-mapped, delayed) remote pose.

    The local impedance controller computes ``f = K (x_d - x) + K_v (v_d - v)``; with

        ``x_d = x + s (x_r - x)`` (rotation: ``slerp(q, q_r, s)``), ``v_d = s v_r``

    it becomes ``f = s K (x_r - x) + K_v (s v_r - v)``: the coupling to the remote side is
    scaled by ``s`` while the damping on the local robot's own (undelayed) velocity stays
    whole. ``s`` comes from :func:`coupling_scale` with the round trip estimated as twice
    the newest feedback packet's one-way delay. With ``s = 1`` the output is the input
    exactly (today's bilateral law); ``s = 0`` is unilateral control, the paper's
    suggestion for considerable delay (Gao et al. 2021, Discussion).

    .. pydrake_system::

        name: DelayAwareFeedback
        input_ports:
        - reference_pose
        - reference_velocity
        - latency
        - age
        - ee_pose
        output_ports:
        - desired_pose
        - desired_velocity
        - coupling

    Ports:
        reference_pose (7), reference_velocity (6): the received, mapped remote pose.
        latency (1): its packet's one-way delay (s).
        age (1): seconds since its packet arrived.
        ee_pose (7): the local robot's measured pose.
        desired_pose (7), desired_velocity (6): for the local controller.
        coupling (1): ``s``.

    Args:
        mode: ``"auto"``, ``"full"`` or ``"none"``.
        round_trip_threshold: ``auto`` keeps ``s = 1`` up to this round trip (s).
        stale_timeout: feedback older than this (s) is stale (``auto``: ``s = 0``).
        ideal_link_period: the packet period (s) of a link that neither delays nor loses
            packets (``ChannelConfig.is_ideal``), or ``None``. Over such a link every
            packet arrives the instant it is sent, once per period, so the latency is 0
            and the age never exceeds the period: with ``stale_timeout`` above it,
            ``auto`` is ``s = 1`` throughout, and is evaluated as ``full`` is (only when
            a packet arrives), in the same floats.
    """

    def __init__(
        self,
        mode: str,
        *,
        round_trip_threshold: float,
        stale_timeout: float,
        ideal_link_period: float | None = None,
    ):
        super().__init__()
        if mode not in MODES:
            raise ValueError(f"feedback mode must be one of {MODES}, got {mode!r}")
        self._mode = mode
        self._threshold, self._timeout = float(round_trip_threshold), float(stale_timeout)
        # Twice the period: the age reaches the period itself (plus a half diagram's
        # sample lag) just before each packet, and must stay clear of the timeout.
        self._always_full = mode == "full" or (
            mode == "auto"
            and ideal_link_period is not None
            and self._timeout > 2.0 * float(ideal_link_period)
        )
        self._pose_in = self.DeclareVectorInputPort("reference_pose", 7)
        self._vel_in = self.DeclareVectorInputPort("reference_velocity", 6)
        self._lat_in = self.DeclareVectorInputPort("latency", 1)
        self._age_in = self.DeclareVectorInputPort("age", 1)
        self._ee_in = self.DeclareVectorInputPort("ee_pose", 7)
        # "full" (and "auto" over an ideal link) never looks at the delay or the local
        # pose: its output changes only with the reference, so the 1 kHz controller does
        # not re-run it on an unchanged 100 Hz packet (BENCHMARKS.md).
        deps = (
            {self._pose_in.ticket(), self._vel_in.ticket()}
            if self._always_full
            else {self.all_input_ports_ticket()}
        )
        # [pose (7), velocity (6), s (1)]: computed once per step and shared by the three
        # outputs (in ``auto`` this runs at 1 kHz: the age changes every step).
        self._out = self.DeclareCacheEntry(
            description="shaped reference",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(14)), calc=self._calc_out
            ),
            prerequisites_of_calc=deps,
        )
        out = {self._out.ticket()}
        self.DeclareVectorOutputPort(
            "desired_pose",
            BasicVector(7),
            lambda c, o: o.SetFromVector(self._out.Eval(c)[:7]),
            prerequisites_of_calc=out,
        )
        self.DeclareVectorOutputPort(
            "desired_velocity",
            BasicVector(6),
            lambda c, o: o.SetFromVector(self._out.Eval(c)[7:13]),
            prerequisites_of_calc=out,
        )
        self.DeclareVectorOutputPort(
            "coupling",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, self._out.Eval(c)[13]),
            prerequisites_of_calc=out,
        )

    @property
    def mode(self) -> str:
        return self._mode

    def _scale(self, context) -> float:
        if self._always_full:
            return 1.0
        if self._mode != "auto":
            return coupling_scale(self._mode, 0.0, self._threshold, False)
        stale = self._age_in.Eval(context)[0] > self._timeout
        return coupling_scale("auto", 2.0 * self._lat_in.Eval(context)[0], self._threshold, stale)

    def _calc_out(self, context, value) -> None:
        y = value.get_mutable_value()
        s = self._scale(context)
        u, uv = self._pose_in.Eval(context), self._vel_in.Eval(context)
        y[13] = s
        if s == 1.0:
            y[:7], y[7:13] = u, uv
            return
        x = self._ee_in.Eval(context)
        q = quat.multiply(
            quat.power(quat.canonical(quat.multiply(u[3:], quat.conjugate(x[3:]))), s), x[3:]
        )
        y[:3] = x[:3] + s * (u[:3] - x[:3])
        y[3:7] = q / np.linalg.norm(q)
        y[7:13] = s * uv


__all__ = ["MODES", "DelayAwareFeedback", "coupling_scale"]
