"""The configs of one side's world: its boxes (table, obstacles, a moving block), its valves, and
the side as a whole (:class:`SideConfig`: robot, posture, gains, gripper, world, interface).

Plain dataclasses (floats, lists of floats, nested dataclasses), loadable with
``pydrake.common.yaml.yaml_load_typed``.
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
from dataclasses import dataclass, field

import numpy as np

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.control.impedance import ImpedanceGains
from drake_teleop.hardware.interface_config import InterfaceConfig
from drake_teleop.robots.panda import GripperConfig
from drake_teleop.robots.robot_config import RobotConfig
from drake_teleop.robots.robot_files import load_robot
from drake_teleop.world.valve_model import ValveParams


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

    def validate(self, what: str = "moving_box") -> None:
        """Raises ``ValueError`` naming the first bad field (``what`` prefixes the names)."""
        if len(self.box.size) != 3 or min(self.box.size) <= 0:
            raise ValueError(f"{what}.box needs 3 positive sizes, got {self.box.size}")
        R = self.box.pose.transform().rotation().matrix()
        if abs(R[2, 2] - 1.0) > 1e-9:
            raise ValueError(f"{what}.box: its z axis must be vertical (roll = pitch = 0)")
        for name in ("mass_kg", "kp", "kd"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{what}.{name} must be > 0, got {v}")
        t_free = 0.0
        for i, m in enumerate(self.moves):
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


@dataclass
class ValveConfig:
    """A valve (see :func:`~drake_teleop.world.valve_model.add_valve`) welded in a side's world.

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
            ``drake_teleop.world.world.add_world``).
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


__all__ = [
    "BoxConfig",
    "BoxMoveConfig",
    "MovingBoxConfig",
    "SideConfig",
    "ValveConfig",
]
