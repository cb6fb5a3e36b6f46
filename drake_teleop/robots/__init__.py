"""Robots as configuration: :class:`RobotConfig` (YAML, one file per shipped robot) and
:func:`add_robot`, which puts any such arm (with its gripper) into a MultibodyPlant.

Shipped: ``panda`` (Franka Emika Panda, 7 joints) and ``arm6`` (our own 6-joint arm built
from primitives), both with the Panda hand; ``drake-teleop robots`` lists them.
"""

from drake_teleop.robots.robot_config import (
    GRIPPER_KINDS,
    RobotConfig,
    RobotError,
    WorkspaceConfig,
)
from drake_teleop.robots.robot_files import (
    load_robot,
    robot_names,
)
from drake_teleop.robots.robot_functions import (
    RobotHandles,
    add_robot,
)
from drake_teleop.robots.robot_kinematics import (
    arm_reach,
    check_robot,
    end_effector_pose,
    solve_start_configuration,
)

__all__ = [
    "GRIPPER_KINDS",
    "RobotConfig",
    "RobotError",
    "RobotHandles",
    "WorkspaceConfig",
    "add_robot",
    "arm_reach",
    "check_robot",
    "end_effector_pose",
    "load_robot",
    "robot_names",
    "solve_start_configuration",
]
