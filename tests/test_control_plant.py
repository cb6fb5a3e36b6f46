"""The controller's control plant (the robot alone) gives the arm's terms of the world's."""

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable

from drake_teleop.robots import load_robot
from drake_teleop.robots.control_plant import make_control_plant
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.trial_setup import make_config
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.sides import initial_finger


def _terms(plant, context, arm, frame, x):
    """[X_WE (16), J (6 n), C v - tau_g (n)] of the arm at state ``x``."""
    plant.SetPositionsAndVelocities(context, arm, x)
    cols = plant.GetVelocitiesFromArray(arm, np.arange(plant.num_velocities(), dtype=float))
    cols = cols.astype(int)
    world = plant.world_frame()
    J = plant.CalcJacobianSpatialVelocity(
        context, JacobianWrtVariable.kV, frame, np.zeros(3), world, world
    )[:, cols]
    comp = (plant.CalcBiasTerm(context) - plant.CalcGravityGeneralizedForces(context))[cols]
    return np.r_[frame.CalcPoseInWorld(context).GetAsMatrix4().ravel(), J.ravel(), comp]


@pytest.mark.parametrize("robot", ["panda", "arm6"])
def test_the_arm_terms_equal_the_world_plants(robot):
    # The valve world: four valves and the block in the remote plant, other trees.
    scene = valve_scene.load_scene("default")
    mapping = valve_fits.direct_mapping(scene)
    robots = {"remote": load_robot(robot)}
    config, _ = make_config(scene, "direct", mapping, valve_trials.TrialParams(), robots=robots)
    world = MakeBilateralTeleopDiagram(config, mapping)
    plant = world.diagram.GetSubsystemByName("remote_plant")
    assert plant.num_bodies() > 8 + 2 * len(scene.remote.valves)  # the valves are in it
    handles = world.robots["remote"]
    control, control_robot = make_control_plant(config.remote, initial_finger(config))
    assert control.num_bodies() < plant.num_bodies()
    n = control.num_positions(control_robot.arm)
    pc, cc = plant.CreateDefaultContext(), control.CreateDefaultContext()
    rng = np.random.default_rng(1)
    lo = control.GetPositionsFromArray(control_robot.arm, control.GetPositionLowerLimits())
    hi = control.GetPositionsFromArray(control_robot.arm, control.GetPositionUpperLimits())
    for _ in range(50):
        x = np.r_[rng.uniform(lo, hi), rng.normal(size=n)]
        a = _terms(plant, pc, handles.arm, handles.end_effector_frame, x)
        b = _terms(control, cc, control_robot.arm, control_robot.end_effector_frame, x)
        np.testing.assert_array_equal(a, b)
