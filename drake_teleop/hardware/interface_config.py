"""How one side of the bilateral diagram reaches its robot: simulated, or over LCM.

Plain dataclasses loadable with ``pydrake.common.yaml.yaml_load_typed``. The LCM defaults
are those of Drake's Franka driver (``RobotLocomotion/drake-franka-driver``: channels
``PANDA_COMMAND`` / ``PANDA_STATUS``, hand ``PANDA_HAND_COMMAND`` / ``PANDA_HAND_STATUS``,
the arm loop at 1 kHz).
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
from dataclasses import dataclass, field

import numpy as np

INTERFACES = ("sim", "lcm")


@dataclass
class InterfaceConfig:
    """One side's robot interface.

    Attributes:
        kind: ``"sim"`` (a simulated MultibodyPlant in the diagram) or ``"lcm"`` (a driver
            speaking ``lcmt_panda_status`` / ``lcmt_panda_command`` in torque mode, e.g.
            Drake's Franka driver or ``drake-teleop fake-panda-driver``).
        lcm_url: the LCM URL; empty is LCM's default (``udpm://239.255.76.67:7667?ttl=0``
            or ``$LCM_DEFAULT_URL``).
        command_channel: where ``lcmt_panda_command`` torque commands go.
        status_channel: where ``lcmt_panda_status`` messages come from.
        hand_command_channel: ``lcmt_schunk_wsg_command`` (finger width, force) for the
            hand driver; empty: the hand is not commanded.
        hand_status_channel: ``lcmt_schunk_wsg_status`` of the hand.
        period: the command period (s): the driver's rate (1 kHz).
        hand_period: the hand command period (s); the hand driver's loop runs at 10 Hz.
        status_timeout: commands stop for good once no valid status arrived for this long
            (s); Drake's driver itself drops commands older than its ``--expire_sec``.
        start_timeout: the run stops if no valid status arrived within this time (s)
            after the start.
        max_lag: the run stops once this diagram's time falls behind the driver's clock
            (the status ``utime``) by more than this (s): a controller slower than real
            time would command ever older states.
        max_start_distance: largest allowed ``|q_measured - q0|`` over the joints (rad) at
            the first status; farther away, no command is ever sent.
    """

    kind: str = "sim"
    lcm_url: str = ""
    command_channel: str = "PANDA_COMMAND"
    status_channel: str = "PANDA_STATUS"
    hand_command_channel: str = "PANDA_HAND_COMMAND"
    hand_status_channel: str = "PANDA_HAND_STATUS"
    period: float = 0.001
    hand_period: float = 0.1
    status_timeout: float = 0.05
    start_timeout: float = 5.0
    max_lag: float = 0.05
    max_start_distance: float = 0.05

    @property
    def is_lcm(self) -> bool:
        return self.kind == "lcm"

    def channels(self) -> list[str]:
        """Every channel this side uses (for clash checks between the two sides)."""
        names = [self.command_channel, self.status_channel]
        if self.hand_command_channel:
            names += [self.hand_command_channel, self.hand_status_channel]
        return names

    def validate(self, where: str = "interface") -> None:
        """Raises ``ValueError`` naming the first bad field (prefixed with ``where``)."""
        if self.kind not in INTERFACES:
            raise ValueError(f"{where}.kind must be one of {INTERFACES}, got {self.kind!r}")
        for name in ("period", "hand_period", "status_timeout", "start_timeout", "max_lag"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{where}.{name} must be a positive number of seconds, got {v!r}")
        if not np.isfinite(self.max_start_distance) or self.max_start_distance <= 0:
            raise ValueError(
                f"{where}.max_start_distance must be > 0 rad, got {self.max_start_distance!r}"
            )
        if self.status_timeout < 2 * self.period:
            raise ValueError(
                f"{where}.status_timeout ({self.status_timeout} s) must be at least two "
                f"command periods ({self.period} s)"
            )
        for name in ("command_channel", "status_channel"):
            if not getattr(self, name):
                raise ValueError(f"{where}.{name} must not be empty")
        if self.hand_command_channel and not self.hand_status_channel:
            raise ValueError(f"{where}.hand_status_channel must be set with hand_command_channel")
        if len(set(self.channels())) != len(self.channels()):
            raise ValueError(f"{where}: the channels must differ, got {self.channels()}")


@dataclass
class FakeDriverConfig:
    """The simulated driver's behaviour (``drake-teleop fake-panda-driver``), as Drake's
    Franka driver in torque mode run with ``--remove_gravity_compensation``: commanded
    torques include gravity compensation and are applied as they are.

    Attributes:
        expire_sec: a command older than this (s, by its arrival) is dropped and the arm
            falls back to gravity compensation plus joint damping (the driver's
            ``--expire_sec`` and its fallback).
        damping: joint damping (Nm s/rad) of that fallback: the driver's ``kd``.
    """

    expire_sec: float = 0.1
    # drake-franka-driver's kd (SetGainsForJointStiffnessErrorToTorque).
    damping: list[float] = field(default_factory=lambda: [37.5, 50.0, 37.5, 25.0, 5.0, 3.75, 2.5])

    def validate(self) -> None:
        if not np.isfinite(self.expire_sec) or self.expire_sec <= 0:
            raise ValueError(f"expire_sec must be > 0 s, got {self.expire_sec!r}")
        d = np.asarray(self.damping, dtype=float)
        if d.shape != (7,) or not np.all(np.isfinite(d)) or np.any(d < 0):
            raise ValueError(f"damping must be 7 finite numbers >= 0, got {self.damping}")


__all__ = ["INTERFACES", "FakeDriverConfig", "InterfaceConfig"]
