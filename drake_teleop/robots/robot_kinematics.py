"""What one robot alone tells, each on a throw-away plant holding only it: its check
against the model (:func:`check_robot`), the end-effector pose at a posture, an IK start
(:func:`solve_start_configuration`) and its reach (:func:`arm_reach`).
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from drake_teleop.robots.robot_config import (
    RobotConfig,
    RobotError,
)
from drake_teleop.robots.robot_functions import (
    RobotHandles,
    add_robot,
)

__all__ = [
    "arm_reach",
    "check_robot",
    "end_effector_pose",
    "solve_start_configuration",
]


def _kinematic_plant(config: RobotConfig, X_WB=None, q0=None):
    plant = MultibodyPlant(0.0)
    robot = add_robot(plant, config, X_WB=X_WB, q0=q0)
    plant.Finalize()
    return plant, robot


def check_robot(config: RobotConfig) -> RobotHandles:
    """Parses the model and checks ``config`` against it: frames, joints, one actuator per
    joint with a finite effort limit, the home posture inside the limits.

    Returns:
        The handles of the robot in a throw-away plant (its limits, finger names...).

    Raises:
        RobotError: naming the first mismatch.
    """
    try:
        plant, robot = _kinematic_plant(config)
    except RobotError:
        raise
    except ValueError as e:
        raise RobotError(f"robot {config.name!r}: q_home: {e}") from None
    # The controllers read the arm's state and write its actuation in position order.
    order = sorted(
        robot.arm_joint_names,
        key=lambda name: plant.GetJointByName(name, robot.arm).position_start(),
    )
    if order != list(robot.arm_joint_names):
        raise RobotError(
            f"robot {config.name!r}: the plant orders the arm joints {order}, not as in "
            f"arm_joints {list(robot.arm_joint_names)}"
        )
    return robot


def end_effector_pose(config: RobotConfig, *, X_WB=None, q0=None) -> RigidTransform:
    """``X_WE``: the end-effector frame's pose in the world at ``q0`` (default home)."""
    plant, robot = _kinematic_plant(config, X_WB, q0)
    return robot.end_effector_frame.CalcPoseInWorld(plant.CreateDefaultContext())


def solve_start_configuration(
    config: RobotConfig,
    X_WE: RigidTransform,
    *,
    X_WB: RigidTransform | None = None,
    q_guess=None,
    position_tolerance: float = 1e-5,
    angle_tolerance: float = 1e-4,
    restarts: int = 8,
    seed: int = 0,
) -> np.ndarray:
    """Arm joint values whose end effector is at ``X_WE`` (inside the joint limits).

    Drake's ``InverseKinematics`` with the pose as constraints and the distance to
    ``q_guess`` (default the home posture; fingers open) as the cost, started at
    ``q_guess``. A non-redundant arm has few solutions and the closest may be across a
    joint limit from the guess, so if the first solve fails it is repeated from up to
    ``restarts`` random in-limit configurations (seeded), keeping the same cost.

    Args:
        config: the robot.
        X_WE: the wanted end-effector pose in the world.
        X_WB: the robot's base pose (default identity).
        q_guess: the arm posture to stay close to (n,); default ``config.q_home``.
        position_tolerance: half-width (m) of the box around the wanted position.
        angle_tolerance: allowed rotation angle (rad) from the wanted orientation.
        restarts: random restarts after a failed first solve.
        seed: the restarts' seed.

    Returns:
        ``(n,)`` arm joint values.

    Raises:
        RuntimeError: no solution found (the pose is out of reach or too close to a limit).
    """
    from pydrake.math import RotationMatrix
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.solvers import Solve

    q_guess = np.asarray(config.q_home if q_guess is None else q_guess, dtype=float)
    plant, robot = _kinematic_plant(config, X_WB, q_guess)
    ik = InverseKinematics(plant)
    E, W = robot.end_effector_frame, plant.world_frame()
    p = X_WE.translation()
    ik.AddPositionConstraint(E, np.zeros(3), W, p - position_tolerance, p + position_tolerance)
    ik.AddOrientationConstraint(E, RotationMatrix(), W, X_WE.rotation(), angle_tolerance)
    q0 = plant.GetPositions(plant.CreateDefaultContext())
    ik.prog().AddQuadraticErrorCost(np.eye(len(q0)), q0, ik.q())
    result = Solve(ik.prog(), q0)
    rng = np.random.default_rng(seed)
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    best = result.GetSolution(ik.q()) if result.is_success() else None
    for _ in range(0 if best is not None else restarts):
        result = Solve(ik.prog(), rng.uniform(lo, hi))
        if result.is_success():
            best = result.GetSolution(ik.q())
            break
    if best is None:
        raise RuntimeError(
            f"no {config.name} configuration reaches the end-effector pose at "
            f"{np.round(p, 3).tolist()} (tried {restarts + 1} starts)"
        )
    return plant.GetPositionsFromArray(robot.arm, best)


def arm_reach(config: RobotConfig, *, samples: int = 3000, seed: int = 0) -> float:
    """How far the flange gets from the shoulder (m): an estimate of the arm's reach.

    The shoulder is the origin of the second arm joint's frame on its parent (for the
    Panda and arm6 a point on the first joint's axis, fixed in the base). The reach is the
    largest shoulder-to-flange distance over ``samples`` uniformly drawn in-limit
    configurations, each of the best five then climbed to a local maximum inside the
    limits (``scipy.optimize.minimize``, L-BFGS-B). Being a maximum found by search, it
    can only under-estimate the true one.
    """
    from scipy.optimize import minimize

    plant, robot = _kinematic_plant(config)
    ctx = plant.CreateDefaultContext()
    shoulder = plant.GetJointByName(config.arm_joints[1], robot.arm).frame_on_parent()
    lo = np.maximum(robot.q_min, -np.pi)
    hi = np.minimum(robot.q_max, np.pi)
    q_rest = plant.GetPositions(ctx)

    def distance(q_arm) -> float:
        plant.SetPositions(ctx, robot.arm, q_arm)
        p_S = shoulder.CalcPoseInWorld(ctx).translation()
        p_F = robot.flange_frame.CalcPoseInWorld(ctx).translation()
        return float(np.linalg.norm(p_F - p_S))

    rng = np.random.default_rng(seed)
    qs = rng.uniform(lo, hi, size=(samples, len(lo)))
    d = np.array([distance(q) for q in qs])
    best = float(d.max())
    for k in np.argsort(d)[-5:]:
        res = minimize(
            lambda q: -distance(q), qs[k], method="L-BFGS-B", bounds=list(zip(lo, hi, strict=True))
        )
        best = max(best, -float(res.fun))
    plant.SetPositions(ctx, q_rest)
    return best
