"""Configs of the bilateral teleoperation diagram (built by :mod:`.bilateral`).

Plain dataclasses (floats, lists of floats, nested dataclasses), loadable with
``pydrake.common.yaml.yaml_load_typed``; :meth:`BilateralTeleopConfig.validate` names the
first bad field.
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
from dataclasses import dataclass, field

import numpy as np

from drake_teleop.common.models import ValveParams
from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.control.impedance import ImpedanceGains
from drake_teleop.hardware.interface_config import InterfaceConfig
from drake_teleop.link.link_config import (
    ChannelConfig,
    FeedbackConfig,
    SafetyConfig,
)
from drake_teleop.operators.scripted_config import OperatorParams
from drake_teleop.robots.panda import PANDA_FINGER_FORCE_MAX
from drake_teleop.robots.robot_config import (
    RobotConfig,
    RobotError,
    load_robot,
)

SIDES = ("local", "remote")


@dataclass
class BoxConfig:
    """A box welded to the world, with collision and visual geometry.

    Attributes:
        size: edge lengths (m) along the box's x, y, z.
        pose: the box centre's pose in the side's world.
        name: geometry name (default ``box<i>``).
    """

    size: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1])
    pose: PoseConfig = field(default_factory=PoseConfig)
    name: str = ""


@dataclass
class BoxMoveConfig:
    """One prescribed move of a :class:`MovingBoxConfig`'s box (a minimum-jerk profile).

    Attributes:
        time_s: when the move starts.
        duration_s: how long it takes.
        xyz: displacement in the box's frame at the move's start (m); z must be 0 (the
            box moves in its horizontal plane).
        yaw_deg: turn about the box's z axis.
    """

    time_s: float = 0.0
    duration_s: float = 1.0
    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    yaw_deg: float = 0.0


@dataclass
class MovingBoxConfig:
    """A box that moves along a prescribed path, carrying the valves marked
    ``on_moving_box``: a body on x and y prismatic and z revolute joints (axes of the
    box's frame at t = 0, so its z must be vertical), each held on the path by a stiff PD
    servo (Drake's actuator PD control).

    Attributes:
        box: the box at t = 0 (size, pose, name).
        moves: the prescribed moves, in time order, not overlapping.
        mass_kg: the box's mass.
        kp, kd: servo gains (N/m and N m/rad; N s/m and N m s/rad).
    """

    box: BoxConfig = field(default_factory=BoxConfig)
    moves: list[BoxMoveConfig] = field(default_factory=list)
    mass_kg: float = 10.0
    kp: float = 2e5
    kd: float = 3e3


@dataclass
class GripperConfig:
    """PD gains of the finger controller (see :class:`GripperController`); unused on a
    side whose robot has no gripper."""

    kp: float = 200.0
    kd: float = 5.0
    force_limit: float = PANDA_FINGER_FORCE_MAX


@dataclass
class ValveConfig:
    """A valve (see :func:`drake_teleop.common.models.add_valve`) welded in a side's world.

    Attributes:
        pose: ``X_WV``, the valve frame (origin on the block face, z the valve axis).
        params: size, damping and friction.
        name: suffix of the model instance name ``<side>_<name>`` (default ``valve<i>``).
        on_moving_box: ride on the side's ``moving_box`` (``pose`` is then the pose at
            t = 0) instead of being welded to the world.
    """

    pose: PoseConfig = field(default_factory=PoseConfig)
    params: ValveParams = field(default_factory=ValveParams)
    name: str = ""
    on_moving_box: bool = False


def _panda() -> RobotConfig:
    # The model itself is parsed (and checked) when the diagram is built.
    return load_robot("panda", check=False)


def _default_table() -> BoxConfig:
    # Top surface at z = 0, where the base stands; reaches in front of the robot.
    return BoxConfig(size=[1.0, 1.2, 0.05], pose=PoseConfig(xyz=[0.3, 0.0, -0.025]), name="table")


@dataclass
class SideConfig:
    """One robot's world.

    Attributes:
        base: ``X_WB``, the robot's base frame (the Panda's ``panda_link0``) in this side's
            world.
        robot: the robot (:class:`~drake_teleop.robots.RobotConfig`; the two sides may
            differ); default the shipped Panda (``drake_teleop/robots/panda.yaml``).
        q0: initial arm configuration (one value per arm joint, rad); empty (the default)
            is the robot's ``q_home`` (for the Panda Franka's ready pose, the hand pointing
            down 0.49 m above the base, 0.31 m in front of it).
        gains: Cartesian impedance gains before scaling; ``None`` (the default) takes the
            robot's ``gains`` (for both shipped robots the paper's remote gains).
        gain_scale: factor on all gains (the paper's local robot uses 0.1).
        nullspace_stiffness: posture spring (Nm/rad) toward ``q0`` in the null space; only
            a redundant robot (more than 6 joints) has one.
        joint_damping: viscous joint damping (Nm s/rad) standing in for the Panda's joint
            friction (see :class:`CartesianImpedanceController`); 0 is the paper's law.
            On an ``lcm`` side it is the robot's, not the controller's: the controller
            leaves it out (a real Panda has its friction) and a fake driver applies it to
            its simulated arm as viscous friction.
        gripper: finger PD gains.
        table: the table the robot stands on.
        with_table: add the table (a flag rather than ``table: None``, because Drake's
            YAML dump omits ``None`` fields, which would bring the default table back).
        obstacles: further boxes welded to the world (e.g. to block the robot in tests).
        valves: valves in this world; they share one :class:`ValveFriction`, and each
            one's state ``[angle, angular rate]`` is logged as ``<side>_<name>_state``.
            Their moving parts never collide with the table or the obstacles (why: in
            ``bilateral_world.add_world``).
        interface: ``sim`` (this world is simulated) or ``lcm`` (a robot driver over LCM:
            Drake's Franka driver or ``drake-teleop fake-panda-driver``); see
            :class:`~drake_teleop.hardware.interface_config.InterfaceConfig`.
        moving_box: at most one :class:`MovingBoxConfig` (a list so that YAML can leave it
            out): a box with prescribed motion that valves can ride on.
    """

    base: PoseConfig = field(default_factory=PoseConfig)
    robot: RobotConfig = field(default_factory=_panda)
    q0: list[float] = field(default_factory=list)
    gains: ImpedanceGains | None = None
    gain_scale: float = 1.0
    nullspace_stiffness: float = 2.0
    joint_damping: float = 1.0
    gripper: GripperConfig = field(default_factory=GripperConfig)
    table: BoxConfig = field(default_factory=_default_table)
    with_table: bool = True
    obstacles: list[BoxConfig] = field(default_factory=list)
    valves: list[ValveConfig] = field(default_factory=list)
    interface: InterfaceConfig = field(default_factory=InterfaceConfig)
    moving_box: list[MovingBoxConfig] = field(default_factory=list)

    def scaled_gains(self) -> ImpedanceGains:
        """``gains`` (or the robot's) times ``gain_scale``."""
        return (self.robot.gains if self.gains is None else self.gains).scaled(self.gain_scale)

    def initial_q(self) -> list[float]:
        """``q0``, or the robot's home posture when ``q0`` is empty."""
        return list(self.q0) if len(self.q0) else list(self.robot.q_home)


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
        safety: the safety layer's limits (``safety.enabled = False``: today's diagram
            without channels and safety systems).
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
            if s.gains is not None:
                try:
                    s.gains.validate()
                except ValueError as e:
                    raise ValueError(f"{side}.gains: {e}") from None
            s.base.transform()
            for i, box in enumerate(s.obstacles + ([s.table] if s.with_table else [])):
                if len(box.size) != 3 or min(box.size) <= 0:
                    raise ValueError(
                        f"{side} box {box.name or i} needs 3 positive sizes, got {box.size}"
                    )
                box.pose.transform()
            if len(s.moving_box) > 1:
                raise ValueError(f"{side}.moving_box: at most one, got {len(s.moving_box)}")
            if any(v.on_moving_box for v in s.valves) and not s.moving_box:
                raise ValueError(f"{side}: a valve is on_moving_box but there is no moving_box")
            for mb in s.moving_box:
                _validate_moving_box(mb, f"{side}.moving_box")
            for i, valve in enumerate(s.valves):
                valve.pose.transform()
                try:
                    valve.params.validate()
                except ValueError as e:
                    raise ValueError(f"{side}.valves[{i}]: {e}") from None
        self._validate_interfaces()
        if len(self.meshcat_offset) != 3:
            raise ValueError(f"meshcat_offset must have 3 entries, got {self.meshcat_offset}")
        self.operator.validate()
        self.channel.validate()
        self.feedback.validate()
        self.safety.validate()
        if not self.safety.enabled and not self.channel.is_ideal():
            raise ValueError("a non-ideal channel needs safety.enabled (the link layer)")

    def _validate_interfaces(self) -> None:
        from drake_teleop.robots.panda import PANDA_ARM_JOINTS

        for side in SIDES:
            s = getattr(self, side)
            s.interface.validate(f"{side}.interface")
            panda = tuple(s.robot.arm_joints) == PANDA_ARM_JOINTS and s.robot.gripper != "none"
            if s.interface.is_lcm and not panda:
                raise ValueError(
                    f"{side}.interface is lcm, which speaks Drake's Franka (Panda) driver "
                    f"messages; {side}.robot is {s.robot.name!r}, not a Panda with its hand"
                )
        a, b = self.local.interface, self.remote.interface
        if a.is_lcm and b.is_lcm and a.lcm_url == b.lcm_url and not a.lcm_url.startswith("memq"):
            shared = sorted(set(a.channels()) & set(b.channels()))
            if shared:
                raise ValueError(
                    f"local.interface and remote.interface share the LCM URL "
                    f"{a.lcm_url or '(default)'} and the channels {shared}: give the two "
                    "robots their own channels (or URLs)"
                )


def _validate_moving_box(mb: MovingBoxConfig, what: str) -> None:
    if len(mb.box.size) != 3 or min(mb.box.size) <= 0:
        raise ValueError(f"{what}.box needs 3 positive sizes, got {mb.box.size}")
    R = mb.box.pose.transform().rotation().matrix()
    if abs(R[2, 2] - 1.0) > 1e-9:
        raise ValueError(f"{what}.box: its z axis must be vertical (roll = pitch = 0)")
    for name in ("mass_kg", "kp", "kd"):
        v = getattr(mb, name)
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{what}.{name} must be > 0, got {v}")
    t_free = 0.0
    for i, m in enumerate(mb.moves):
        if not (np.isfinite(m.time_s) and m.time_s >= t_free):
            raise ValueError(
                f"{what}.moves[{i}].time_s = {m.time_s} must be >= {t_free} (moves in time "
                "order, not overlapping)"
            )
        if not (np.isfinite(m.duration_s) and m.duration_s > 0):
            raise ValueError(f"{what}.moves[{i}].duration_s must be > 0, got {m.duration_s}")
        xyz = np.asarray(m.xyz, dtype=float)
        if xyz.shape != (3,) or not np.isfinite(xyz).all() or xyz[2] != 0:
            raise ValueError(f"{what}.moves[{i}].xyz must be 3 finite numbers with z = 0")
        if not np.isfinite(m.yaw_deg):
            raise ValueError(f"{what}.moves[{i}].yaw_deg must be finite")
        t_free = m.time_s + m.duration_s


__all__ = [
    "SIDES",
    "BilateralTeleopConfig",
    "BoxConfig",
    "BoxMoveConfig",
    "MovingBoxConfig",
    "ChannelConfig",
    "FeedbackConfig",
    "GripperConfig",
    "PoseConfig",
    "SafetyConfig",
    "SideConfig",
    "ValveConfig",
]
