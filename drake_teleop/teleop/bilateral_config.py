"""The config of the bilateral teleoperation diagram (built by :mod:`.bilateral`): the two
sides (:class:`~drake_teleop.world.world_config.SideConfig`), the operator, the rates, the
contact model and the link.

Plain dataclasses (floats, lists of floats, nested dataclasses), loadable with
``pydrake.common.yaml.yaml_load_typed``; :meth:`BilateralTeleopConfig.validate` names the
first bad field.
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
from dataclasses import dataclass, field

import numpy as np

from drake_teleop.hardware.interface_config import FakeDriverConfig
from drake_teleop.link.link_config import (
    ChannelConfig,
    FeedbackConfig,
    SafetyConfig,
)
from drake_teleop.operators.scripted_config import OperatorParams
from drake_teleop.robots.panda import PANDA_ARM_JOINTS
from drake_teleop.robots.robot_config import RobotError
from drake_teleop.world.world_config import SideConfig

SIDES = ("local", "remote")
#: The ``contact_model`` names Drake's ``MultibodyPlantConfig`` accepts.
CONTACT_MODELS = ("point", "hydroelastic", "hydroelastic_with_fallback")
#: The ``discrete_contact_approximation`` names it accepts ("": the plant's default).
DISCRETE_CONTACT_APPROXIMATIONS = ("sap", "tamsi", "lagged", "similar", "")


def _pose(pose, what: str) -> None:
    try:
        pose.transform()
    except ValueError as e:
        raise ValueError(f"{what}: {e}") from None


#: The ways to evaluate an arm's control stack (``BilateralTeleopConfig.arm_control``).
ARM_CONTROLS = ("systems", "fused")


def _non_negative(value, what: str) -> None:
    if not np.isfinite(value) or value < 0:
        raise ValueError(f"{what} must be a finite number >= 0, got {value!r}")


@dataclass
class BilateralTeleopConfig:
    """The whole bilateral setup.

    Attributes:
        time_step: plant step (s); the torque loop runs at this rate.
        reference_period: period (s) of the zero-order holds on the reference paths
            (0.01: the paper's 100 Hz; ``time_step`` evaluates the mappings every tick).
        reference_latency_s: the mapping's evaluation time (s): a mapped reference
            reaches the other robot only this long after its evaluation started, and the
            next evaluation starts only then (:class:`LatentReferenceHold`; update rate
            ``1 / max(reference_period, latency)``). 0 with ``reference_latency_measured``
            false (the default) is a plain zero-order hold, evaluation taking no time.
        reference_latency_measured: use each evaluation's measured wall-clock time as its
            latency (``reference_latency_s`` is then ignored).
        discrete_contact_approximation: ``"sap"``, ``"lagged"``, ... (MultibodyPlantConfig).
        contact_model: ``"point"``, ``"hydroelastic_with_fallback"``, ...
        local: the operator's robot (gains scaled by 0.1 as in the paper).
        remote: the teleoperated robot.
        operator: the scripted operator's arm impedance and limits.
        log_period: publish period (s) of the loggers (poses, forces, torques, widths).
        reference_log_period: publish period (s) of the reference loggers (1 ms, to see
            the hold's steps).
        meshcat_offset: where the remote world is drawn in Meshcat relative to the local
            one (m), so both show side by side.
        channel: the network on each direction (default: ideal).
        feedback: the delay-aware haptic feedback law (default ``auto``: full coupling
            at zero delay).
        safety: the safety layer's limits (``safety.enabled = False``: the diagram
            without channels and safety systems).
        fake_drivers: the ``lcm`` sides whose driver is simulated in this same diagram
            (:func:`~drake_teleop.hardware.fake_driver.add_fake_panda_driver`, the side's
            world being the simulated one), on that side's LCM (give it a ``memq://``
            one: nothing leaves the process).
        fake_driver: the fake drivers' expiry and fallback damping.
        meshcat_publish_period: the Meshcat visualizers' period (s); ``None``: Drake's
            default (1/64 s).
        arm_control: how each arm's controller and torque guard are evaluated:
            ``"systems"`` (the default) as a :class:`CartesianImpedanceController` with
            its terms from Drake's plant and a :class:`TorqueGuard`; ``"fused"`` as one
            :class:`~drake_teleop.control.arm_stack.ArmControlStack` (the same laws, its
            terms from compiled kinematics and dynamics equal to Drake's to about 1e-13,
            so the floats of a run differ from the default's at that level).
    """

    time_step: float = 1e-3
    reference_period: float = 0.01
    reference_latency_s: float = 0.0
    reference_latency_measured: bool = False
    discrete_contact_approximation: str = "sap"
    contact_model: str = "point"
    local: SideConfig = field(default_factory=lambda: SideConfig(gain_scale=0.1))
    remote: SideConfig = field(default_factory=SideConfig)
    operator: OperatorParams = field(default_factory=OperatorParams)
    log_period: float = 0.01
    reference_log_period: float = 0.001
    meshcat_offset: list[float] = field(default_factory=lambda: [0.0, 1.6, 0.0])
    channel: ChannelConfig = field(default_factory=ChannelConfig)
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    fake_drivers: list[str] = field(default_factory=list)
    fake_driver: FakeDriverConfig = field(default_factory=FakeDriverConfig)
    meshcat_publish_period: float | None = None
    arm_control: str = "systems"

    def validate(self) -> None:
        """Raises ``ValueError`` naming the first bad field."""
        for name in ("time_step", "reference_period", "log_period", "reference_log_period"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a positive number of seconds, got {v!r}")
        if not np.isfinite(self.reference_latency_s) or self.reference_latency_s < 0:
            raise ValueError(
                f"reference_latency_s must be >= 0 seconds, got {self.reference_latency_s!r}"
            )
        # Checked here, not when the plants are built: a name Drake does not know would
        # otherwise stop the run after the diagram's other parts were made.
        if self.contact_model not in CONTACT_MODELS:
            raise ValueError(
                f"contact_model must be one of {list(CONTACT_MODELS)}, got {self.contact_model!r}"
            )
        if self.discrete_contact_approximation not in DISCRETE_CONTACT_APPROXIMATIONS:
            raise ValueError(
                "discrete_contact_approximation must be one of "
                f"{[n for n in DISCRETE_CONTACT_APPROXIMATIONS if n]}, "
                f"got {self.discrete_contact_approximation!r}"
            )
        ratio = self.reference_period / self.time_step
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"reference_period ({self.reference_period}) must be a multiple "
                f"of time_step ({self.time_step})"
            )
        for side in SIDES:
            s = getattr(self, side)
            try:
                s.robot.validate()
            except RobotError as e:
                raise ValueError(f"{side}.robot: {e}") from None
            n = s.robot.num_joints
            if len(s.q0) not in (0, n) or not np.isfinite(s.q0).all():
                raise ValueError(
                    f"{side}.q0 must be empty (the robot's home) or {n} finite joint values "
                    f"(robot {s.robot.name!r}), got {s.q0}"
                )
            if not np.isfinite(s.gain_scale) or s.gain_scale <= 0:
                raise ValueError(f"{side}.gain_scale must be > 0, got {s.gain_scale}")
            _non_negative(s.nullspace_stiffness, f"{side}.nullspace_stiffness")
            _non_negative(s.joint_damping, f"{side}.joint_damping")
            for name in ("kp", "kd"):
                _non_negative(getattr(s.gripper, name), f"{side}.gripper.{name}")
            if not np.isfinite(s.gripper.force_limit) or s.gripper.force_limit <= 0:
                raise ValueError(
                    f"{side}.gripper.force_limit must be > 0 N, got {s.gripper.force_limit!r}"
                )
            if s.gains is not None:
                try:
                    s.gains.validate()
                except ValueError as e:
                    raise ValueError(f"{side}.gains: {e}") from None
            _pose(s.base, f"{side}.base")
            boxes = [(f"obstacles[{i}]", b) for i, b in enumerate(s.obstacles)]
            for i, (where, box) in enumerate(
                boxes + ([("table", s.table)] if s.with_table else [])
            ):
                if len(box.size) != 3 or min(box.size) <= 0:
                    raise ValueError(
                        f"{side} box {box.name or i} needs 3 positive sizes, got {box.size}"
                    )
                _pose(box.pose, f"{side}.{where}.pose")
            if len(s.moving_box) > 1:
                raise ValueError(f"{side}.moving_box: at most one, got {len(s.moving_box)}")
            if any(v.on_moving_box for v in s.valves) and not s.moving_box:
                raise ValueError(f"{side}: a valve is on_moving_box but there is no moving_box")
            for mb in s.moving_box:
                mb.validate(f"{side}.moving_box")
            for i, valve in enumerate(s.valves):
                _pose(valve.pose, f"{side}.valves[{i}].pose")
                try:
                    valve.params.validate()
                except ValueError as e:
                    raise ValueError(f"{side}.valves[{i}]: {e}") from None
        self._validate_interfaces()
        if len(self.meshcat_offset) != 3:
            raise ValueError(f"meshcat_offset must have 3 entries, got {self.meshcat_offset}")
        p = self.meshcat_publish_period
        if p is not None and not (np.isfinite(p) and p > 0):
            raise ValueError(f"meshcat_publish_period must be > 0 s or None, got {p!r}")
        if self.arm_control not in ARM_CONTROLS:
            raise ValueError(
                f"arm_control must be one of {list(ARM_CONTROLS)}, got {self.arm_control!r}"
            )
        self.operator.validate()
        self.channel.validate()
        self.feedback.validate()
        self.safety.validate()
        if not self.safety.enabled and not self.channel.is_ideal():
            raise ValueError("a non-ideal channel needs safety.enabled (the link layer)")

    def _validate_interfaces(self) -> None:
        for side in SIDES:
            s = getattr(self, side)
            s.interface.validate(f"{side}.interface")
            panda = tuple(s.robot.arm_joints) == PANDA_ARM_JOINTS and s.robot.gripper != "none"
            if s.interface.is_lcm and not panda:
                raise ValueError(
                    f"{side}.interface is lcm, which speaks Drake's Franka (Panda) driver "
                    f"messages; {side}.robot is {s.robot.name!r}, not a Panda with its hand"
                )
        for side in self.fake_drivers:
            if side not in SIDES:
                raise ValueError(f"fake_drivers: {side!r} is not a side; choose from {SIDES}")
            if not getattr(self, side).interface.is_lcm:
                raise ValueError(f"a fake driver on {side} needs {side}.interface.kind = 'lcm'")
        for side in SIDES:
            s = getattr(self, side)
            if s.interface.is_lcm and side not in self.fake_drivers and s.valves:
                raise ValueError(
                    f"{side} has valves but talks to a real robot over LCM: a real valve's "
                    "angle is not measured here; use a fake driver (--fake-driver) or no valves"
                )
        try:
            self.fake_driver.validate()
        except ValueError as e:
            raise ValueError(f"fake_driver.{e}") from None
        a, b = self.local.interface, self.remote.interface
        if a.is_lcm and b.is_lcm and a.lcm_url == b.lcm_url and not a.lcm_url.startswith("memq"):
            shared = sorted(set(a.channels()) & set(b.channels()))
            if shared:
                raise ValueError(
                    f"local.interface and remote.interface share the LCM URL "
                    f"{a.lcm_url or '(default)'} and the channels {shared}: give the two "
                    "robots their own channels (or URLs)"
                )


__all__ = [
    "ARM_CONTROLS",
    "CONTACT_MODELS",
    "DISCRETE_CONTACT_APPROXIMATIONS",
    "SIDES",
    "BilateralTeleopConfig",
]
