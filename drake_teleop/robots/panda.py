"""The Franka Emika Panda: Franka's published numbers, the gains of its hand's finger
controller (:class:`GripperConfig`) and a shortcut to add one.

The simulation reads the Panda's limits from its model files
(``models/panda/*.urdf``, through :func:`~drake_teleop.robots.robot_functions.add_robot`);
the constants here are Franka's datasheet values those files were written from, kept so
tests can check the files against them and for what is about the hand rather than an arm
(finger travel and force, used by any robot with ``gripper: panda_hand``).

Panda frames (see ``models/README.md``): ``panda_link0`` is the arm base, ``panda_link8``
the flange, ``panda_hand`` the hand mount (flange turned by -pi/4 about its z axis) and
``panda_hand_tcp`` the tool centre point between the finger pads, 0.1034 m along the hand
z axis. The arm and the hand are separate model instances, so the arm's actuation input
port has the 7 joint torques and the hand's the 2 finger forces.
"""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_teleop.robots.robot_files import load_robot
from drake_teleop.robots.robot_functions import (
    RobotHandles,
    add_robot,
)

#: Our model of the Panda arm (the hand is
#: :data:`~drake_teleop.robots.robot_functions.PANDA_HAND_URL`).
PANDA_ARM_URL = "package://drake_teleop_models/panda/panda_arm.urdf"

PANDA_ARM_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_FINGER_JOINTS: tuple[str, ...] = ("panda_finger_joint1", "panda_finger_joint2")

#: Franka's published joint limits (rad, rad/s, N m), joints 1..7.
PANDA_Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
PANDA_Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
PANDA_V_MAX = np.array([2.175] * 4 + [2.61] * 3)
PANDA_TAU_MAX = np.array([87.0] * 4 + [12.0] * 3)
#: Finger travel per finger (m), the hand's continuous force (N) and finger speed (m/s).
PANDA_FINGER_MIN = 0.0
PANDA_FINGER_MAX = 0.04
PANDA_FINGER_FORCE_MAX = 70.0
PANDA_FINGER_V_MAX = 0.2

#: Franka's "ready" pose: elbow up, flange pointing down in front of the base (the
#: ``q_home`` of ``robots/panda.yaml``).
PANDA_Q_HOME = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])

#: Flange (panda_link8) to hand mount, and hand mount to tool centre point.
X_FLANGE_HAND = RigidTransform(RotationMatrix.MakeZRotation(-np.pi / 4), np.zeros(3))
PANDA_TCP_OFFSET = 0.1034
X_HAND_TCP = RigidTransform(np.array([0.0, 0.0, PANDA_TCP_OFFSET]))


@dataclass
class GripperConfig:
    """PD gains and force limit of the finger controller
    (:class:`~drake_teleop.control.gripper.GripperController`), for the Panda hand; unused
    on a side whose robot has no gripper."""

    kp: float = 200.0
    kd: float = 5.0
    force_limit: float = PANDA_FINGER_FORCE_MAX


def add_panda(
    plant,
    *,
    name_prefix: str = "",
    X_WB: RigidTransform | None = None,
    q0=None,
) -> RobotHandles:
    """Adds a Panda arm and hand: :func:`add_robot` with the shipped ``panda`` config.

    Args:
        plant: an unfinalised plant.
        name_prefix: scopes the model instance names (``"<prefix>::panda"``,
            ``"<prefix>::panda_hand"``).
        X_WB: pose of ``panda_link0`` in the world (default identity).
        q0: 7 arm joint angles (fingers open) or 9 values with the two finger positions;
            default the ready pose, fingers open.
    """
    panda = load_robot("panda", check=False)
    return add_robot(plant, panda, name_prefix=name_prefix, X_WB=X_WB, q0=q0)


__all__ = [
    "GripperConfig",
    "PANDA_ARM_JOINTS",
    "PANDA_ARM_URL",
    "PANDA_FINGER_FORCE_MAX",
    "PANDA_FINGER_JOINTS",
    "PANDA_FINGER_MAX",
    "PANDA_FINGER_MIN",
    "PANDA_FINGER_V_MAX",
    "PANDA_Q_HOME",
    "PANDA_Q_MAX",
    "PANDA_Q_MIN",
    "PANDA_TAU_MAX",
    "PANDA_TCP_OFFSET",
    "PANDA_V_MAX",
    "X_FLANGE_HAND",
    "X_HAND_TCP",
    "add_panda",
]
