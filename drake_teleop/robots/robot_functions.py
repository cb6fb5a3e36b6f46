"""Robots from their configs: add one to a plant.

:func:`add_robot` parses a :class:`~drake_teleop.robots.robot_config.RobotConfig`'s arm
model, welds its base to the world, welds the gripper (if any) to the flange, sets the
default posture and returns :class:`RobotHandles`, whose joint position, velocity and
torque limits are read from the model, never from constants. What one robot alone tells
(its check against the model, end-effector pose, an IK start, its reach) is in
:mod:`~drake_teleop.robots.robot_kinematics`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, Frame, ModelInstanceIndex

from drake_teleop.common.models import (
    PACKAGE_NAME,
    add_model_package,
)
from drake_teleop.robots.robot_config import (
    RobotConfig,
    RobotError,
)

#: The Panda hand model, welded to the flange of any arm with ``gripper: panda_hand``.
PANDA_HAND_URL = f"package://{PACKAGE_NAME}/panda/panda_hand.urdf"
#: The hand's mounting frame (welded to the flange, turned by ``hand_mount_rpy_deg``).
PANDA_HAND_FRAME = "panda_hand"


@dataclass(frozen=True)
class RobotHandles:
    """What :func:`add_robot` added to a plant.

    Attributes:
        config: the robot's config.
        arm: the arm's model instance (one actuator per arm joint, in ``arm_joint_names``
            order).
        hand: the hand's model instance, or ``None`` without a gripper.
        base_frame: welded to the world at ``X_WB``.
        flange_frame: where the hand mounts.
        hand_frame: the hand's mounting frame, or ``None``.
        end_effector_frame: the frame E the controllers move (the hand's tool centre
            point for the Panda hand).
        arm_joint_names: the arm joints, base to flange.
        finger_joint_names: the hand's finger joints (empty without a hand).
        q0: the arm's default positions (n,), set on the joints.
        finger_q0: the fingers' default positions, set on the joints.
        X_WB: the pose of the base in the world.
        q_min, q_max: the arm joints' position limits (n,), from the model.
        v_max: the arm joints' velocity limits (n,), from the model.
        tau_max: the arm actuators' effort limits (n,), from the model.
        finger_min, finger_max: the finger joints' position limits, from the model.
    """

    config: RobotConfig
    arm: ModelInstanceIndex
    hand: ModelInstanceIndex | None
    base_frame: Frame
    flange_frame: Frame
    hand_frame: Frame | None
    end_effector_frame: Frame
    arm_joint_names: tuple[str, ...]
    finger_joint_names: tuple[str, ...]
    q0: np.ndarray
    finger_q0: np.ndarray
    X_WB: RigidTransform
    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray
    tau_max: np.ndarray
    finger_min: np.ndarray
    finger_max: np.ndarray

    @property
    def num_joints(self) -> int:
        return len(self.arm_joint_names)

    @property
    def redundant(self) -> bool:
        """More joints than the 6 a full pose needs (the Panda's 7): a null space exists."""
        return self.num_joints > 6


def _rotation(rpy_deg) -> RollPitchYaw:
    return RollPitchYaw(np.deg2rad(np.asarray(rpy_deg, dtype=float)))


def _instance_joints(plant: MultibodyPlant, instance) -> list:
    """The joints with positions in ``instance``, in the order they were added (for a
    serial chain that is also the order of their positions once the plant is
    finalised; :func:`check_robot` verifies it)."""
    joints = [plant.get_joint(i) for i in plant.GetJointIndices(instance)]
    return [j for j in joints if j.num_positions() > 0]


def _one_limit(values) -> float:
    return float(np.asarray(values, dtype=float).ravel()[0])


def _arm_limits(plant: MultibodyPlant, arm, config: RobotConfig):
    """Checks the arm instance against ``config`` and reads its limits."""
    who = f"robot {config.name!r}"
    joints = _instance_joints(plant, arm)
    names = [j.name() for j in joints]
    if names != list(config.arm_joints):
        raise RobotError(
            f"{who}: arm_joints {list(config.arm_joints)} do not match the model's moving "
            f"joints {names} (same names, base to flange, and no others in the arm model)"
        )
    for j in joints:
        if j.num_positions() != 1 or j.num_velocities() != 1:
            raise RobotError(f"{who}: joint {j.name()!r} must have one degree of freedom")
    # (GetJointActuatorIndices(instance) is empty before Finalize.)
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    actuators = [a for a in actuators if a.model_instance() == arm]
    driven = [a.joint().name() for a in actuators]
    if driven != names:
        raise RobotError(
            f"{who}: the model's actuators drive {driven}; every arm joint needs exactly one "
            f"actuator, in arm_joints order ({names})"
        )
    q_min = np.array([_one_limit(j.position_lower_limits()) for j in joints])
    q_max = np.array([_one_limit(j.position_upper_limits()) for j in joints])
    v_max = np.array([_one_limit(j.velocity_upper_limits()) for j in joints])
    tau_max = np.array([a.effort_limit() for a in actuators], dtype=float)
    bad = np.flatnonzero(~np.isfinite(tau_max) | (tau_max <= 0))
    if bad.size:
        raise RobotError(
            f"{who}: joint {names[int(bad[0])]!r} has no finite effort limit in the model "
            "(the controller saturates at the model's limits)"
        )
    return q_min, q_max, v_max, tau_max


def _check_positions(q, lo, hi, names, what: str) -> None:
    bad = np.flatnonzero((q < lo) | (q > hi))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{what}[{i}] = {q[i]:.4f} is outside {names[i]}'s limits [{lo[i]}, {hi[i]}]"
        )


def _initial_positions(q0, robot: RobotHandles) -> tuple[np.ndarray, np.ndarray]:
    """``q0`` (n arm values, or n plus one per finger) split and checked against the
    limits in ``robot``; fingers default to open."""
    n, nf = robot.num_joints, len(robot.finger_joint_names)
    q = np.asarray(q0, dtype=float).ravel()
    if q.shape not in ((n,), (n + nf,)):
        counts = f"{n} (arm)" + (f" or {n + nf} (arm + fingers)" if nf else "")
        raise ValueError(f"q0 must have {counts} entries, got {q.shape[0]}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"q0 has non-finite entries: {q}")
    arm_q0 = q[:n].copy()
    finger_q0 = q[n:].copy() if nf and q.size == n + nf else robot.finger_max.copy()
    _check_positions(arm_q0, robot.q_min, robot.q_max, robot.arm_joint_names, "q0")
    if nf and (np.any(finger_q0 < robot.finger_min) or np.any(finger_q0 > robot.finger_max)):
        raise ValueError(
            f"finger positions {finger_q0} outside "
            f"[{robot.finger_min.min()}, {robot.finger_max.max()}] m"
        )
    return arm_q0, finger_q0


def add_robot(
    plant: MultibodyPlant,
    config: RobotConfig,
    *,
    name_prefix: str = "",
    X_WB: RigidTransform | None = None,
    q0=None,
) -> RobotHandles:
    """Adds the arm (and its gripper) of ``config`` to ``plant``, base welded at ``X_WB``.

    Args:
        plant: an unfinalised plant (registered with a SceneGraph for geometry and the
            hand's collision filters).
        config: the robot.
        name_prefix: scopes the model instance names (``"<prefix>::<model>"``) so several
            robots fit in one plant; empty keeps the models' own names.
        X_WB: pose of ``config.base_frame`` in the world (default identity).
        q0: the default configuration: ``n`` arm joint values (fingers open) or ``n`` plus
            one per finger; default ``config.q_home``, fingers open.

    Returns:
        :class:`RobotHandles`.

    Raises:
        ValueError: the plant is finalised, or ``q0`` is malformed or out of the model's
            limits.
        RobotError: the model does not match ``config``.
    """
    if plant.is_finalized():
        raise ValueError("add_robot needs an unfinalised MultibodyPlant")
    config.validate()
    if q0 is not None:
        # Check q0 against the model's limits in a throw-away plant first, so that a bad
        # q0 leaves the caller's plant untouched.
        scratch = add_robot(MultibodyPlant(0.0), config)
        _initial_positions(q0, scratch)
    X_WB = RigidTransform() if X_WB is None else RigidTransform(X_WB)
    parser = Parser(plant, name_prefix)
    add_model_package(parser)
    who = f"robot {config.name!r}"
    try:
        instances = parser.AddModels(url=config.model_url)
    except Exception as e:  # Drake raises RuntimeError for missing or malformed files.
        msg = " ".join(str(e).split())
        raise RobotError(f"{who}: cannot load {config.model_url}: {msg}") from None
    if len(instances) != 1:
        raise RobotError(f"{who}: {config.model_url} must hold one model, has {len(instances)}")
    (arm,) = instances

    def frame(name, instance, field):
        if not plant.HasFrameNamed(name, instance):
            raise RobotError(f"{who}: {field} {name!r} is not a frame of the model")
        return plant.GetFrameByName(name, instance)

    base = frame(config.base_frame, arm, "base_frame")
    flange = frame(config.flange_frame, arm, "flange_frame")
    q_min, q_max, v_max, tau_max = _arm_limits(plant, arm, config)
    plant.WeldFrames(plant.world_frame(), base, X_WB)

    hand = hand_frame = None
    finger_names: tuple[str, ...] = ()
    finger_min = finger_max = np.zeros(0)
    if config.gripper == "panda_hand":
        (hand,) = parser.AddModels(url=PANDA_HAND_URL)
        hand_frame = plant.GetFrameByName(PANDA_HAND_FRAME, hand)
        plant.WeldFrames(
            flange, hand_frame, RigidTransform(_rotation(config.hand_mount_rpy_deg), np.zeros(3))
        )
        fingers = _instance_joints(plant, hand)
        finger_names = tuple(j.name() for j in fingers)
        finger_min = np.array([_one_limit(j.position_lower_limits()) for j in fingers])
        finger_max = np.array([_one_limit(j.position_upper_limits()) for j in fingers])
        scene_graph = parser.scene_graph()
        if scene_graph is not None and config.hand_excluded_links:
            for link in config.hand_excluded_links:
                if not plant.HasBodyNamed(link, arm):
                    raise RobotError(f"{who}: hand_excluded_links: no link {link!r} in the arm")
            arm_set = plant.CollectRegisteredGeometries(
                [plant.GetBodyByName(link, arm) for link in config.hand_excluded_links]
            )
            hand_set = plant.CollectRegisteredGeometries(
                [plant.get_body(i) for i in plant.GetBodyIndices(hand)]
            )
            scene_graph.collision_filter_manager().Apply(
                CollisionFilterDeclaration().ExcludeBetween(arm_set, hand_set)
            )

    E = frame(config.end_effector_frame, arm if hand is None else hand, "end_effector_frame")
    X_E = RigidTransform(_rotation(config.end_effector_rpy_deg), config.end_effector_xyz)
    if not X_E.IsExactlyIdentity():
        E = plant.AddFrame(FixedOffsetFrame(f"{config.name}_end_effector", E, X_E))

    handles = RobotHandles(
        config=config,
        arm=arm,
        hand=hand,
        base_frame=base,
        flange_frame=flange,
        hand_frame=hand_frame,
        end_effector_frame=E,
        arm_joint_names=tuple(config.arm_joints),
        finger_joint_names=finger_names,
        q0=np.zeros(0),
        finger_q0=np.zeros(0),
        X_WB=X_WB,
        q_min=q_min,
        q_max=q_max,
        v_max=v_max,
        tau_max=tau_max,
        finger_min=finger_min,
        finger_max=finger_max,
    )
    # The default configuration, checked against the model's limits.
    arm_q0, finger_q0 = _initial_positions(config.q_home if q0 is None else q0, handles)
    for name, value in zip(config.arm_joints, arm_q0, strict=True):
        plant.GetJointByName(name, arm).set_default_positions([value])
    for name, value in zip(finger_names, finger_q0, strict=True):
        plant.GetJointByName(name, hand).set_default_positions([value])
    return dataclasses.replace(handles, q0=arm_q0, finger_q0=finger_q0)


__all__ = [
    "PANDA_HAND_URL",
    "RobotHandles",
    "add_robot",
]
