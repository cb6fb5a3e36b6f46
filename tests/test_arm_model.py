"""The compiled arm model (control.arm_model) gives Drake's kinematics and dynamics."""

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.control.arm_model import ArmModel
from drake_teleop.robots import load_robot
from drake_teleop.robots.control_plant import make_control_plant
from drake_teleop.world.world_config import SideConfig

TOL = 1e-10


def _control_plant(robot: str):
    # A turned and shifted base, and fingers away from zero: nothing may assume identity.
    side = SideConfig(
        robot=load_robot(robot), base=PoseConfig(xyz=[0.3, -0.2, 0.75], rpy_deg=[5, -10, 40])
    )
    return make_control_plant(side, finger_q=0.021)


@pytest.mark.parametrize("robot", ["panda", "arm6"])
def test_the_arm_model_equals_drake_on_random_states(robot):
    plant, handles = _control_plant(robot)
    assert handles.hand is not None  # the hand and its fingers are in the model's links
    arm, E = handles.arm, handles.end_effector_frame
    model = ArmModel(plant, arm, E)
    n = plant.num_velocities(arm)
    assert model.n == n
    ctx = plant.CreateDefaultContext()
    world = plant.world_frame()
    cols = plant.GetVelocitiesFromArray(arm, np.arange(plant.num_velocities(), dtype=float))
    cols = cols.astype(int)
    lo, hi = handles.q_min, handles.q_max
    rng = np.random.default_rng(7)
    for _ in range(30):
        q, v, vd = rng.uniform(lo, hi), rng.normal(size=n) * 2.0, rng.normal(size=n)
        plant.SetPositionsAndVelocities(ctx, arm, np.r_[q, v])
        X_WE = E.CalcPoseInWorld(ctx)
        R, p = model.end_effector_pose(q)
        np.testing.assert_allclose(R, X_WE.rotation().matrix(), rtol=0, atol=TOL)
        np.testing.assert_allclose(p, X_WE.translation(), rtol=0, atol=TOL)
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, E, np.zeros(3), world, world
        )[:, cols]
        np.testing.assert_allclose(model.jacobian(q), J, rtol=0, atol=TOL)
        bias = plant.CalcBiasTerm(ctx)[cols]
        assert np.abs(bias).max() > 0.1  # a moving arm: the check is not of zeros
        np.testing.assert_allclose(model.bias(q, v), bias, rtol=0, atol=TOL)
        tau_g = plant.CalcGravityGeneralizedForces(ctx)[cols]
        np.testing.assert_allclose(model.gravity_forces(q), tau_g, rtol=0, atol=TOL)
        M = plant.CalcMassMatrix(ctx)[np.ix_(cols, cols)]
        np.testing.assert_allclose(model.mass_matrix(q), M, rtol=0, atol=TOL)
        # Inverse dynamics with an acceleration: M vdot + C v - tau_g.
        np.testing.assert_allclose(
            model.inverse_dynamics(q, v, vd), M @ vd + bias - tau_g, rtol=0, atol=TOL
        )
        # The controller's terms in one call.
        pose, Jt, V, comp = np.empty(7), np.empty((6, n)), np.empty(6), np.empty(n)
        model.terms(q, v, pose, Jt, V, comp)
        np.testing.assert_allclose(pose[:3], X_WE.translation(), rtol=0, atol=TOL)
        np.testing.assert_allclose(
            pose[3:], X_WE.rotation().ToQuaternion().wxyz(), rtol=0, atol=TOL
        )
        np.testing.assert_allclose(Jt, J, rtol=0, atol=TOL)
        np.testing.assert_allclose(V, J @ v, rtol=0, atol=TOL)
        np.testing.assert_allclose(comp, bias - tau_g, rtol=0, atol=TOL)


def test_the_hand_counts_in_the_arm_dynamics():
    # The hand (0.73 kg) and its fingers hang on the last link: leaving them out would
    # change gravity on the arm by far more than the tolerance.
    plant, handles = _control_plant("panda")
    model = ArmModel(plant, handles.arm, handles.end_effector_frame)
    hand_mass = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(handles.hand))
    assert hand_mass > 0.7
    assert model.mass[-1] > hand_mass
