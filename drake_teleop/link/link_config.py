"""Configs of the link between the two sides: the network, the delay-aware feedback and
the safety layer (wired by :mod:`.link_functions`; the manual's docs/link.md, measured in
docs/reports/RELIABILITY.md).

Plain dataclasses loadable with ``pydrake.common.yaml.yaml_load_typed``; every
``validate`` names the first bad field. The defaults are the ideal channel, full feedback
at zero delay, and safety limits that never bind in the valve trials (checked: the same
logs to 1e-12 as the diagram without the layer, ``tests/test_link.py``).
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
from dataclasses import dataclass, field

import numpy as np

FEEDBACK_MODES = ("auto", "full", "none")


@dataclass
class OutageConfig:
    """A window during which every packet sent (both directions) is lost.

    Attributes:
        start_s: simulated time the outage begins (s).
        duration_s: its length (s).
    """

    start_s: float = 0.0
    duration_s: float = 0.0


@dataclass
class ChannelConfig:
    """The network between the two sides, applied to each direction separately (local to
    remote reference, remote to local feedback, the gripper command).

    A packet is sent every ``reference_period`` (in step with the 100 Hz holds). Each one
    arrives ``delay_s + U(0, jitter_s)`` after it was sent, or is lost: independently
    with probability ``loss`` when ``burst_length <= 1``, otherwise by a two-state
    Gilbert-Elliott chain (every packet of the "bad" state lost) whose stationary loss
    rate is ``loss`` and whose mean run of lost packets is ``burst_length``. Packets
    sent during an outage are lost. The receiver keeps the newest packet by send time
    (a late, reordered packet never overrides a newer one).

    Attributes:
        delay_s: fixed one-way delay (s).
        jitter_s: width of the uniform extra delay (s).
        loss: long-run fraction of packets lost, in ``[0, 1)``.
        burst_length: mean number of consecutive losses (1: independent losses).
        outages: outage windows.
        seed: seed of the draws (each direction draws its own stream from it).
    """

    delay_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0
    burst_length: float = 1.0
    outages: list[OutageConfig] = field(default_factory=list)
    seed: int = 0

    def is_ideal(self) -> bool:
        """No delay, jitter, loss or outage: every packet arrives the instant it is sent."""
        return (
            self.delay_s == 0.0
            and self.jitter_s == 0.0
            and self.loss == 0.0
            and not any(o.duration_s > 0 for o in self.outages)
        )

    def validate(self) -> None:
        for name in ("delay_s", "jitter_s"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"channel.{name} must be a finite number >= 0, got {v!r}")
        if not np.isfinite(self.loss) or not 0.0 <= self.loss < 1.0:
            raise ValueError(f"channel.loss must be in [0, 1), got {self.loss!r}")
        if not np.isfinite(self.burst_length) or self.burst_length < 1.0:
            raise ValueError(f"channel.burst_length must be >= 1, got {self.burst_length!r}")
        if self.burst_length > 1 and self.loss / (self.burst_length * (1 - self.loss)) > 1:
            raise ValueError(
                f"channel.loss {self.loss} with bursts of {self.burst_length} packets is "
                "impossible (the good state would have to last under one packet)"
            )
        for i, o in enumerate(self.outages):
            if not (np.isfinite(o.start_s) and np.isfinite(o.duration_s)):
                raise ValueError(f"channel.outages[{i}] must be finite, got {o}")
            if o.start_s < 0 or o.duration_s < 0:
                raise ValueError(f"channel.outages[{i}] needs start_s, duration_s >= 0, got {o}")


@dataclass
class FeedbackConfig:
    """How much of the remote side the operator feels (the local robot's coupling).

    The local controller's force is ``f = s K (x_r - x) + K_v (s v_r - v)`` (and the same
    for rotation): the coupling to the backward-mapped remote pose ``x_r`` is scaled by
    ``s`` while the local damping on the robot's own velocity stays whole. ``full`` is
    ``s = 1`` (today's bilateral law), ``none`` is ``s = 0`` (unilateral: the operator
    feels only the local robot's damping), and ``auto``

        ``s = min(1, round_trip_threshold_s / T_rt)``

    with ``T_rt`` twice the measured one-way delay of the newest feedback packet (the
    channel is taken as symmetric), and ``s = 0`` while the feedback is stale (no new
    packet for ``SafetyConfig.stale_timeout_s``). Keeping ``s K T_rt`` constant past the
    threshold follows the delay-dependent passivity conditions for PD-coupled
    teleoperators (Lee & Spong, "Passive bilateral teleoperation with constant time
    delay", IEEE T-RO 22(2), 2006: stiffness times round trip bounded by the damping),
    and the paper's Discussion (Gao et al. 2021, Sec. VIII): under considerable delay the
    haptic feedback should be decreased, toward unilateral control.

    Attributes:
        mode: ``"auto"``, ``"full"`` or ``"none"``.
        round_trip_threshold_s: round trip (s) up to which ``auto`` keeps the full
            coupling; the default is ``2 K_v / K_p`` of the local gains (2 x 2 / 60 s).
    """

    mode: str = "auto"
    round_trip_threshold_s: float = 2.0 * 2.0 / 60.0

    def validate(self) -> None:
        if self.mode not in FEEDBACK_MODES:
            raise ValueError(f"feedback.mode must be one of {FEEDBACK_MODES}, got {self.mode!r}")
        v = self.round_trip_threshold_s
        if not np.isfinite(v) or v <= 0:
            raise ValueError(f"feedback.round_trip_threshold_s must be > 0, got {v!r}")


@dataclass
class SafetyConfig:
    """Limits of the safety layer on the remote side (see :mod:`drake_teleop.link.safety`).

    Reference limits apply per 100 Hz sample of the remote reference; the defaults are
    about 2.5 to 7 times the peaks of the one-valve trial (0.18 m/s, 0.73 m/s^2,
    1.7 rad/s, 4.4 rad/s^2), so that they never bind there. The torque guard's defaults
    are Franka's documented torque-rate limit (1000 Nm/s) and walls 0.15 rad inside the
    joint limits, which the valve trials never reach (closest: 0.5 rad).

    Attributes:
        enabled: ``False`` builds today's diagram without channels, feedback shaping and
            safety systems (the references pass the holds straight to the controllers).
        max_speed: linear speed limit of the remote reference (m/s).
        max_angular_speed: angular speed limit (rad/s).
        max_acceleration: linear acceleration limit (m/s^2).
        max_angular_acceleration: angular acceleration limit (rad/s^2).
        engage: ramp the remote reference from the remote robot's pose at start and on
            resume after a stale period.
        engage_speed: the ramp's linear speed (m/s).
        engage_angular_speed: the ramp's angular speed (rad/s).
        engage_tolerance: within this distance (m) ...
        engage_angular_tolerance: ... and angle (rad) of the mapped reference the ramp
            hands over to tracking.
        stale_timeout_s: a reference (or feedback) with no new packet for longer than
            this is stale: the remote robot holds its pose (gravity compensated).
        mapping_fault_limit_s: a trial fails when the mapping's output stays faulty
            (raised or non-finite) for longer than this.
        torque_rate_limit: joint torque-rate limit (Nm/s) of both robots; ``inf`` off.
        joint_wall_margin: width (rad) of the repulsive zone inside each joint limit.
        joint_wall_stiffness: its stiffness (Nm/rad).
        joint_wall_damping: its damping (Nm s/rad), acting only inside the zone.
    """

    enabled: bool = True
    max_speed: float = 0.5
    max_angular_speed: float = 4.0
    max_acceleration: float = 5.0
    max_angular_acceleration: float = 30.0
    engage: bool = True
    engage_speed: float = 0.1
    engage_angular_speed: float = 0.5
    engage_tolerance: float = 0.005
    engage_angular_tolerance: float = 0.05
    stale_timeout_s: float = 0.1
    mapping_fault_limit_s: float = 0.5
    torque_rate_limit: float = 1000.0
    joint_wall_margin: float = 0.15
    joint_wall_stiffness: float = 50.0
    joint_wall_damping: float = 2.0

    def validate(self) -> None:
        for name in (
            "max_speed",
            "max_angular_speed",
            "max_acceleration",
            "max_angular_acceleration",
            "engage_speed",
            "engage_angular_speed",
            "engage_tolerance",
            "engage_angular_tolerance",
            "stale_timeout_s",
            "mapping_fault_limit_s",
            "torque_rate_limit",
        ):
            v = getattr(self, name)
            if np.isnan(v) or v <= 0:
                raise ValueError(f"safety.{name} must be > 0 (inf: no limit), got {v!r}")
        for name in ("joint_wall_margin", "joint_wall_stiffness", "joint_wall_damping"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"safety.{name} must be finite and >= 0, got {v!r}")


__all__ = ["FEEDBACK_MODES", "ChannelConfig", "FeedbackConfig", "OutageConfig", "SafetyConfig"]
