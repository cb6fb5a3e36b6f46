"""The plant a controller computes its robot's kinematics and dynamics in."""

from pydrake.multibody.plant import MultibodyPlant

from drake_teleop.robots.robot_functions import (
    RobotHandles,
    add_robot,
)


def make_control_plant(side_config, finger_q: float) -> tuple[MultibodyPlant, RobotHandles]:
    """A finalized continuous plant of one side's robot alone, at its base (no scene graph,
    no scenery, no valves).

    The impedance controller evaluates ``J``, ``C v`` and ``tau_g`` of the arm here rather
    than in the world's plant: the world's other bodies (valves, blocks) are separate
    trees, so the arm's terms are the same floats (checked to 0 difference over random
    states in ``tests/test_control_plant.py``), at about two thirds of the cost (BENCHMARKS.md,
    real-time factor). A robot over LCM has no world plant; this is its model.

    Args:
        side_config: the side's ``SideConfig`` (``robot``, ``base``, ``q0``).
        finger_q: each finger's position (m) when the robot has the Panda hand (they stay
            there: the controller sets the arm's state only).
    """
    plant = MultibodyPlant(0.0)
    q0 = list(side_config.initial_q())
    if side_config.robot.gripper == "panda_hand":
        q0 += [finger_q, finger_q]
    robot = add_robot(plant, side_config.robot, X_WB=side_config.base.transform(), q0=q0)
    plant.Finalize()
    return plant, robot


__all__ = ["make_control_plant"]
