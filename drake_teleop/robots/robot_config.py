"""What a robot is, as data: :class:`RobotConfig` (one YAML file per shipped robot).

A robot is an arm model (a URDF/SDFormat file in our ``drake_teleop_models`` package or
elsewhere), the frames and joints the controllers need, its home posture, its gripper, its
default Cartesian impedance gains and the box (in its base frame) where it grasps
comfortably. Joint position, velocity and torque limits are *not* here: they are read
from the model (:func:`drake_teleop.robots.robot_functions.add_robot`).

The shipped robots are ``drake_teleop/robots/<name>.yaml``;
:func:`~drake_teleop.robots.robot_files.load_robot` takes a name or a path to a YAML file of
the same schema.
"""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
from dataclasses import dataclass, field

import numpy as np

from drake_teleop.common.errors import ConfigError
from drake_teleop.control.impedance import ImpedanceGains

#: Gripper kinds :func:`~drake_teleop.robots.robot_functions.add_robot` knows.
GRIPPER_KINDS = ("panda_hand", "none")


class RobotError(ConfigError):
    """A robot config (name, file or field) is unknown or malformed (an ``InputError``: the
    commands print it as one line, exit status 2)."""


@dataclass
class WorkspaceConfig:
    """An axis-aligned box in the robot's base frame B: where grasp points are comfortable.

    The valve scenes' checks require every grasp point inside it (the hand pointing
    along whatever the grasp needs; the box is chosen so such grasps are reachable away
    from the joint limits and singularities).

    Attributes:
        x, y, z: ``[low, high]`` (m) along B's axes.
    """

    x: list[float] = field(default_factory=lambda: [0.30, 0.70])
    y: list[float] = field(default_factory=lambda: [-0.40, 0.40])
    z: list[float] = field(default_factory=lambda: [0.15, 0.65])

    def bounds(self) -> np.ndarray:
        """``(3, 2)``: rows x, y, z of ``[low, high]``."""
        return np.array([self.x, self.y, self.z], dtype=float)

    def contains(self, p_BG) -> bool:
        """Whether the point ``p_BG`` (base frame) lies inside the box (edges included)."""
        b = self.bounds()
        p = np.asarray(p_BG, dtype=float)
        return bool(np.all((b[:, 0] <= p) & (p <= b[:, 1])))

    def describe(self) -> str:
        return f"x {list(self.x)}, y {list(self.y)}, z {list(self.z)}"


@dataclass
class RobotConfig:
    """One robot: its model, frames, joints, posture, gripper, gains and workspace.

    Attributes:
        name: a short identifier (shown in summaries and by ``drake-teleop robots``).
        model_url: the arm model, a ``package://`` URL (our models are
            ``package://drake_teleop_models/...``) or a ``file://`` URL. The model holds
            the arm only (its own model instance), with one actuator per arm joint.
        base_frame: the frame welded to the world at the side's ``X_WB``.
        flange_frame: the arm's last frame, where the hand mounts.
        arm_joints: the arm's joint names, base to flange (at least 6, each actuated).
        q_home: the home posture, one value per arm joint (rad or m), inside the limits.
        gripper: ``"panda_hand"`` (the Panda hand as a separate model instance welded to
            the flange) or ``"none"``.
        hand_mount_rpy_deg: rotation (roll-pitch-yaw, degrees) of the hand's mounting
            frame relative to the flange (the Panda's hand sits turned by -45 degrees about
            the flange z axis). Used only with a hand.
        hand_excluded_links: arm links whose collision geometry is never checked against
            the hand's (the Panda's wrist primitives graze the hand box where the real,
            tapered links clear it).
        end_effector_frame: the frame E the controllers move, before ``end_effector_xyz``:
            with ``gripper: panda_hand`` a frame of the hand (``panda_hand_tcp``, between
            the finger pads), else a frame of the arm (e.g. the flange).
        end_effector_xyz, end_effector_rpy_deg: an optional fixed offset of E from
            ``end_effector_frame`` (m, degrees); zero uses that frame itself.
        gains: default Cartesian impedance gains (before a side's ``gain_scale``).
        workspace: where grasps are comfortable, in the base frame.
    """

    name: str = ""
    model_url: str = ""
    base_frame: str = ""
    flange_frame: str = ""
    arm_joints: list[str] = field(default_factory=list)
    q_home: list[float] = field(default_factory=list)
    gripper: str = "panda_hand"
    hand_mount_rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    hand_excluded_links: list[str] = field(default_factory=list)
    end_effector_frame: str = "panda_hand_tcp"
    end_effector_xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    end_effector_rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    gains: ImpedanceGains = field(default_factory=ImpedanceGains)
    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)

    @property
    def num_joints(self) -> int:
        return len(self.arm_joints)

    def validate(self) -> None:
        """Checks what can be checked without the model; raises :class:`RobotError` naming
        the first bad field. (:func:`~drake_teleop.robots.robot_kinematics.check_robot`
        also parses the model and checks the names and the home posture against it.)"""
        who = f"robot {self.name!r}" if self.name else "robot"
        if not self.name or not self.name.replace("_", "").replace("-", "").isalnum():
            raise RobotError(f"{who}: name must be a non-empty identifier, got {self.name!r}")
        if not self.model_url.startswith(("package://", "file://")):
            raise RobotError(
                f"{who}: model_url must be a package:// or file:// URL, got {self.model_url!r}"
            )
        for name in ("base_frame", "flange_frame", "end_effector_frame"):
            if not getattr(self, name):
                raise RobotError(f"{who}: {name} must name a frame of the model")
        if len(self.arm_joints) < 6:
            raise RobotError(
                f"{who}: arm_joints needs at least 6 joints (the controller tracks a full "
                f"6-D pose), got {len(self.arm_joints)}"
            )
        if len(set(self.arm_joints)) != len(self.arm_joints):
            raise RobotError(f"{who}: arm_joints has duplicates: {self.arm_joints}")
        q = np.asarray(self.q_home, dtype=float)
        if q.shape != (len(self.arm_joints),) or not np.isfinite(q).all():
            raise RobotError(
                f"{who}: q_home must be {len(self.arm_joints)} finite values (one per arm "
                f"joint), got {self.q_home}"
            )
        if self.gripper not in GRIPPER_KINDS:
            raise RobotError(f"{who}: gripper must be one of {GRIPPER_KINDS}, got {self.gripper!r}")
        for name in (
            "hand_mount_rpy_deg",
            "end_effector_xyz",
            "end_effector_rpy_deg",
        ):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.isfinite(v).all():
                raise RobotError(f"{who}: {name} must be 3 finite numbers, got {v.tolist()}")
        try:
            self.gains.validate()
        except ValueError as e:
            raise RobotError(f"{who}: gains: {e}") from None
        b = np.asarray([self.workspace.x, self.workspace.y, self.workspace.z], dtype=float)
        if b.shape != (3, 2) or not np.isfinite(b).all() or not (b[:, 0] < b[:, 1]).all():
            raise RobotError(
                f"{who}: workspace x, y, z must each be [low, high] with low < high, got "
                f"{self.workspace.describe()}"
            )


__all__ = [
    "GRIPPER_KINDS",
    "RobotConfig",
    "RobotError",
    "WorkspaceConfig",
]
