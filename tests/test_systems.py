"""Tests of the LeafSystems in drake_teleop.systems (short simulations and fixed inputs)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, ExternallyAppliedSpatialForce
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_teleop.control.gripper import GripperController
from drake_teleop.mappings import (
    DirectMapping,
    Poses,
)
from drake_teleop.mappings import quaternion as quat
from drake_teleop.operators.scripted import ScriptedOperator
from drake_teleop.operators.scripted_config import (
    OperatorParams,
    Waypoint,
)
from drake_teleop.teleop.mapping_system import PoseMappingSystem

RNG = np.random.default_rng(7)
# Local points the iterative mapping is fitted on; test inputs lie near them, where the
# mapping differs from the identity.
FIT_X = np.random.default_rng(3).uniform([0.3, -0.3, 0.2], [0.7, 0.3, 0.6], size=(4, 3))


def _pose_vel(rng):
    p = FIT_X[rng.integers(len(FIT_X))] + rng.normal(scale=0.01, size=3)
    q = quat.normalize(rng.normal(size=4))
    V = rng.normal(size=6) * 0.3
    return p, q, V


def _iterative_mapping():
    from drake_teleop.mappings import IterativeMapping

    rng = np.random.default_rng(4)
    x = FIT_X
    qa = quat.normalize(rng.normal(size=(4, 4)))
    x2 = x + rng.normal(scale=0.04, size=x.shape)
    qb = quat.multiply(quat.from_axis_angle(rng.normal(size=(4, 3)), rng.uniform(0.1, 0.4, 4)), qa)
    return IterativeMapping.fit(Poses(x, qa), Poses(x2, qb))


def _mappings():
    out = [
        DirectMapping(
            quat.from_axis_angle(np.array([0.3, -0.5, 0.8]), 0.7), np.array([0.05, -0.1, 0.02])
        )
    ]
    out.append(_iterative_mapping())
    return out


@pytest.mark.parametrize("mapping", _mappings(), ids=lambda m: m.kind)
@pytest.mark.parametrize("direction", ["forward", "backward"])
def test_pose_mapping_system_matches_mapping_functions(mapping, direction):
    system = PoseMappingSystem(mapping, direction=direction)
    context = system.CreateDefaultContext()
    moved = 0.0
    for _ in range(3):
        p, q, V = _pose_vel(RNG)
        system.GetInputPort("ee_pose").FixValue(context, np.r_[p, q])
        system.GetInputPort("ee_velocity").FixValue(context, V)
        pose = system.GetOutputPort("desired_pose").Eval(context)
        vel = system.GetOutputPort("desired_velocity").Eval(context)
        if direction == "forward":
            p2, q2 = mapping.forward(p, q)
            v2, w2 = mapping.forward_velocity(p, q, V[3:], V[:3])
        else:
            p2, q2 = mapping.backward(p, q)
            v2, w2 = mapping.backward_velocity(p, q, V[3:], V[:3])
        np.testing.assert_allclose(pose, np.r_[p2, q2], atol=1e-12)
        np.testing.assert_allclose(vel, np.r_[w2, v2], atol=1e-12)
        moved = max(moved, np.linalg.norm(pose[:3] - p))
    # Non-trivial inputs: the mapping really moved the poses.
    assert moved > 5e-3


def test_pose_mapping_system_evaluates_once_per_input_change():
    system = PoseMappingSystem(DirectMapping.identity(3))
    context = system.CreateDefaultContext()
    p, q, V = _pose_vel(RNG)
    system.GetInputPort("ee_pose").FixValue(context, np.r_[p, q])
    system.GetInputPort("ee_velocity").FixValue(context, V)
    assert np.isnan(system.eval_stats(context).last_eval_time_s)
    for _ in range(3):
        system.GetOutputPort("desired_pose").Eval(context)
        system.GetOutputPort("desired_velocity").Eval(context)
    stats = system.eval_stats(context)
    assert stats.eval_count == 1
    # The one evaluation was timed (NaN before): its time is the mean.
    assert 0 < stats.last_eval_time_s < 1.0
    assert stats.mean_eval_time_ms == pytest.approx(1e3 * stats.last_eval_time_s)
    system.GetInputPort("ee_velocity").FixValue(context, 2 * V)
    np.testing.assert_allclose(system.GetOutputPort("desired_velocity").Eval(context), 2 * V)
    assert system.eval_stats(context).eval_count == 2
    # Another context of the same system keeps its own count; resetting one leaves the
    # other alone.
    other = system.CreateDefaultContext()
    system.GetInputPort("ee_pose").FixValue(other, np.r_[p, q])
    system.GetInputPort("ee_velocity").FixValue(other, V)
    assert system.eval_stats(other).eval_count == 0
    system.GetOutputPort("desired_pose").Eval(other)
    assert system.eval_stats(other).eval_count == 1
    assert system.eval_stats(context).eval_count == 2
    system.reset_timing(context)
    assert system.eval_stats(context).eval_count == 0
    assert np.isnan(system.eval_stats(context).mean_eval_time_ms)
    assert system.eval_stats(other).eval_count == 1


def test_pose_mapping_system_rejects_bad_arguments():
    with pytest.raises(ValueError, match="3D mapping"):
        PoseMappingSystem(DirectMapping.identity(2))
    with pytest.raises(ValueError, match="direction"):
        PoseMappingSystem(DirectMapping.identity(3), direction="sideways")
    with pytest.raises(TypeError, match="Mapping"):
        PoseMappingSystem(object())


def test_gripper_controller_pd_and_force_limit():
    g = GripperController(kp=200.0, kd=5.0, force_limit=20.0)
    ctx = g.CreateDefaultContext()
    g.GetInputPort("hand_state").FixValue(ctx, [0.01, 0.02, 0.1, -0.1])
    g.GetInputPort("width_command").FixValue(ctx, [0.04])
    f = g.GetOutputPort("actuation").Eval(ctx)
    np.testing.assert_allclose(f, [200 * 0.01 - 0.5, 0.5])
    assert g.GetOutputPort("width").Eval(ctx)[0] == pytest.approx(0.03)
    g.GetInputPort("width_command").FixValue(ctx, [5.0])  # clipped to 0.08 (0.04 a finger)
    np.testing.assert_allclose(g.GetOutputPort("actuation").Eval(ctx), [5.5, 4.5])
    stiff = GripperController(kp=2000.0, kd=5.0, force_limit=20.0)
    ctx = stiff.CreateDefaultContext()
    stiff.GetInputPort("hand_state").FixValue(ctx, [0.01, 0.02, 0.1, -0.1])
    stiff.GetInputPort("width_command").FixValue(ctx, [0.0])
    np.testing.assert_allclose(stiff.GetOutputPort("actuation").Eval(ctx), [-20.0, -20.0])
    with pytest.raises(ValueError, match="force_limit"):
        GripperController(force_limit=0.0)


def _floating_body_scene(script, params=None):
    """A free 2 kg body without gravity, held by the scripted operator."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=1e-3)
    body = plant.AddRigidBody(
        "hand", SpatialInertia(2.0, np.zeros(3), UnitInertia.SolidSphere(0.05))
    )
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    plant.Finalize()
    from pydrake.systems.framework import LeafSystem

    class _BodyState(LeafSystem):
        """Pose and spatial velocity of the body (a test fixture, not a system under test)."""

        def __init__(self):
            super().__init__()
            self.DeclareAbstractInputPort("poses", plant.get_body_poses_output_port().Allocate())
            self.DeclareAbstractInputPort(
                "vels", plant.get_body_spatial_velocities_output_port().Allocate()
            )
            self.DeclareVectorOutputPort("pose", 7, self._pose)
            self.DeclareVectorOutputPort("vel", 6, self._vel)

        def _pose(self, c, o):
            X = self.get_input_port(0).Eval(c)[body.index()]
            o.SetFromVector(np.r_[X.translation(), X.rotation().ToQuaternion().wxyz()])

        def _vel(self, c, o):
            o.SetFromVector(self.get_input_port(1).Eval(c)[body.index()].get_coeffs())

    st = builder.AddSystem(_BodyState())
    builder.Connect(plant.get_body_poses_output_port(), st.get_input_port(0))
    builder.Connect(plant.get_body_spatial_velocities_output_port(), st.get_input_port(1))
    op = builder.AddSystem(ScriptedOperator(plant, body.body_frame(), script, params=params))
    builder.Connect(st.GetOutputPort("pose"), op.GetInputPort("ee_pose"))
    builder.Connect(st.GetOutputPort("vel"), op.GetInputPort("ee_velocity"))
    builder.Connect(
        op.GetOutputPort("applied_spatial_force"), plant.get_applied_spatial_force_input_port()
    )
    diagram = builder.Build()
    return diagram, plant, body, op


def test_scripted_operator_follows_closed_loop_script():
    X1 = RigidTransform(RollPitchYaw(0.0, 0.0, 0.6), [0.2, 0.0, 0.0])
    X2 = RigidTransform(RollPitchYaw(0.3, 0.0, 0.6), [0.2, 0.15, 0.1])
    script = [
        Waypoint(
            X1,
            duration_s=1.0,
            gripper_width=0.02,
            position_tolerance=0.005,
            angle_tolerance=0.05,
            timeout_s=3.0,
        ),
        Waypoint(
            np.r_[X2.translation(), X2.rotation().ToQuaternion().wxyz()],
            duration_s=1.0,
            gripper_width=0.06,
            position_tolerance=0.005,
            angle_tolerance=0.05,
            timeout_s=3.0,
            hold_s=0.2,
        ),
    ]
    diagram, plant, body, op = _floating_body_scene(script)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    op_ctx = op.GetMyContextFromRoot(ctx)
    sim.Initialize()
    sim.AdvanceTo(0.5)
    # Mid-segment: the commanded width is between the start (0.08) and the goal (0.02).
    w = op.GetOutputPort("gripper_width").Eval(op_ctx)[0]
    assert 0.02 < w < 0.08
    assert op.waypoint_index(op_ctx) == 0
    wrench = op.GetOutputPort("wrench").Eval(op_ctx)
    assert np.linalg.norm(wrench[3:]) > 0.1  # it is pulling
    sim.AdvanceTo(6.0)
    assert op.is_done(op_ctx)
    assert op.timeouts(op_ctx) == 0  # a free body arrives: no waypoint timed out
    assert op.GetOutputPort("done").Eval(op_ctx)[0] == 1.0
    assert op.GetOutputPort("waypoint_index").Eval(op_ctx)[0] == 2
    X = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(ctx), body)
    assert np.linalg.norm(X.translation() - X2.translation()) < 0.005
    assert X.rotation().inverse().multiply(X2.rotation()).ToAngleAxis().angle() < 0.05
    assert op.GetOutputPort("gripper_width").Eval(op_ctx)[0] == pytest.approx(0.06)
    forces = op.GetOutputPort("applied_spatial_force").Eval(op_ctx)
    assert len(forces) == 1 and isinstance(forces[0], ExternallyAppliedSpatialForce)


def test_scripted_operator_holds_a_gated_waypoint_while_busy():
    """A wait_until_ready waypoint: the hand stays there while busy is 1, goes on at 0;
    unconnected busy never holds it (the default behaviour)."""
    X1 = RigidTransform([0.1, 0.0, 0.0])
    X2 = RigidTransform([0.1, 0.1, 0.0])
    tol = dict(position_tolerance=0.005, angle_tolerance=0.05, timeout_s=3.0)
    script = [
        Waypoint(X1, duration_s=0.5, wait_until_ready=True, **tol),
        Waypoint(X2, duration_s=0.5, **tol),
    ]
    runs = {}
    for busy in (None, 1.0):
        diagram, plant, body, op = _floating_body_scene(script)
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        op_ctx = op.GetMyContextFromRoot(ctx)
        if busy is not None:
            op.GetInputPort("busy").FixValue(op_ctx, [busy])
        sim.AdvanceTo(1.5)
        X = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(ctx), body)
        runs[busy] = (op.waypoint_index(op_ctx), X.translation(), op.wait_s(op_ctx))
        if busy is not None:
            op.GetInputPort("busy").FixValue(op_ctx, [0.0])
            sim.AdvanceTo(2.8)
            X = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(ctx), body)
            resumed = (op.is_done(op_ctx), X.translation(), op.wait_s(op_ctx))
    # Unconnected: it has gone on to X2 by 1.5 s, never waiting.
    assert runs[None][0] >= 1 and runs[None][2] == 0.0
    assert runs[None][1][1] > 0.05
    # Busy: still at X1 at 1.5 s (arrived ~0.6 s, so it waited most of a second).
    index, p, waited = runs[1.0]
    assert index == 0 and np.linalg.norm(p - X1.translation()) < 0.005
    assert 0.5 < waited < 1.0
    # Released at 1.5 s: it reaches X2 and the wait stops counting.
    done, p, waited_after = resumed
    assert done and np.linalg.norm(p - X2.translation()) < 0.005
    assert waited_after == pytest.approx(waited, abs=0.011)


def test_scripted_operator_saturates_and_times_out_when_held():
    far = RigidTransform([2.0, 0.0, 0.0])
    params = OperatorParams(max_force=5.0, max_torque=0.5)
    script = [Waypoint(far, duration_s=0.2, timeout_s=0.3)]
    diagram, plant, body, op = _floating_body_scene(script, params)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    op_ctx = op.GetMyContextFromRoot(ctx)
    peak = 0.0
    sim.Initialize()
    for t in np.arange(0.05, 0.3, 0.05):
        sim.AdvanceTo(t)
        wrench = op.GetOutputPort("wrench").Eval(op_ctx)
        peak = max(peak, np.linalg.norm(wrench[3:]))
        assert np.linalg.norm(wrench[3:]) <= 5.0 + 1e-9
        assert np.linalg.norm(wrench[:3]) <= 0.5 + 1e-9
    assert peak == pytest.approx(5.0)
    # The motion took 0.2 s, but the operator waits for arrival (up to 0.3 s more).
    sim.AdvanceTo(0.45)
    assert op.waypoint_index(op_ctx) == 0 and not op.is_done(op_ctx)
    sim.AdvanceTo(0.8)
    # The body (m = 2 kg, a <= 2.5 m/s^2) cannot reach 2 m in 0.8 s: the waypoint times out.
    assert op.is_done(op_ctx) and op.timeouts(op_ctx) == 1


def test_scripted_operator_script_is_per_context():
    goal = RigidTransform([0.2, 0.0, 0.0])
    diagram, plant, body, op = _floating_body_scene([Waypoint(goal, duration_s=0.2)])
    default, empty = Simulator(diagram), Simulator(diagram)
    empty_op = op.GetMyMutableContextFromRoot(empty.get_mutable_context())
    op.set_script(empty_op, [])
    assert op.num_waypoints(empty_op) == 0
    default_op = op.GetMyContextFromRoot(default.get_context())
    assert op.num_waypoints(default_op) == 1  # the constructor's script stays the default
    for sim in (default, empty):
        sim.Initialize()
        sim.AdvanceTo(0.5)
    # With no waypoints the hand holds the start pose; the default script moved the body.
    assert op.is_done(empty_op) and op.waypoint_index(empty_op) == 0
    np.testing.assert_array_equal(op.GetOutputPort("hand_target").Eval(empty_op)[:3], 0.0)
    assert op.is_done(default_op) and op.waypoint_index(default_op) == 1
    X = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(default.get_context()), body)
    assert X.translation()[0] > 0.15
    # A running context given a shorter script than its progress is done, not broken.
    sim = Simulator(diagram)
    op_ctx = op.GetMyMutableContextFromRoot(sim.get_mutable_context())
    far = RigidTransform([0.4, 0.0, 0.0])
    op.set_script(op_ctx, [Waypoint(goal, duration_s=0.2), Waypoint(far, duration_s=1.0)])
    sim.Initialize()
    sim.AdvanceTo(0.5)
    assert op.waypoint_index(op_ctx) == 1 and not op.is_done(op_ctx)
    op.set_script(op_ctx, [Waypoint(goal)])
    sim.AdvanceTo(0.52)
    assert op.is_done(op_ctx)


def test_operator_hand_force_is_each_contexts_own_wrench_at_the_end_effector():
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import FixedOffsetFrame

    plant = MultibodyPlant(0.0)
    body = plant.AddRigidBody("hand", SpatialInertia.SolidSphereWithMass(1.0, 0.05))
    E = plant.AddFrame(FixedOffsetFrame("E", body.body_frame(), RigidTransform([0, 0, 0.1])))
    plant.Finalize()
    params = OperatorParams()
    # No script and no initialization: the hand target rests at the origin, unrotated.
    op = ScriptedOperator(plant, E, [], params=params)
    force_port, wrench_port = op.GetOutputPort("applied_spatial_force"), op.GetOutputPort("wrench")
    c1 = op.CreateDefaultContext()
    op.GetInputPort("ee_pose").FixValue(c1, [0.01, 0, 0, 1, 0, 0, 0])
    op.GetInputPort("ee_velocity").FixValue(c1, [0, 0, 0, 0.2, 0, 0])
    (f1,) = force_port.Eval(c1)
    # A second context, evaluated with other inputs in between, keeps c1's wrench apart.
    c2 = op.CreateDefaultContext()
    op.GetInputPort("ee_pose").FixValue(c2, [0.0, -0.02, 0, 1, 0, 0, 0])
    op.GetInputPort("ee_velocity").FixValue(c2, np.zeros(6))
    (f2,) = force_port.Eval(c2)
    # Unsaturated spring-damper: f = K (0 - p) + D (0 - v), no torque.
    k, d = params.stiffness, params.damping
    expected1 = [0, 0, 0, -k * 0.01 - d * 0.2, 0, 0]
    expected2 = [0, 0, 0, 0, k * 0.02, 0]
    np.testing.assert_allclose(f1.F_Bq_W.get_coeffs(), expected1, atol=1e-12)
    np.testing.assert_allclose(f2.F_Bq_W.get_coeffs(), expected2, atol=1e-12)
    np.testing.assert_allclose(wrench_port.Eval(c1), expected1, atol=1e-12)
    np.testing.assert_allclose(wrench_port.Eval(c2), expected2, atol=1e-12)
    for f in (f1, f2):
        assert f.body_index == body.index()
        np.testing.assert_array_equal(f.p_BoBq_B, [0, 0, 0.1])


def test_scripted_operator_rejects_bad_script():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=1e-3)
    plant.Finalize()
    frame = plant.world_body().body_frame()
    with pytest.raises(ValueError, match=r"script\[0\].pose"):
        ScriptedOperator(plant, frame, [Waypoint(np.r_[0, 0, 0, 2.0, 0, 0, 0])])
    with pytest.raises(ValueError, match=r"script\[1\]"):
        ScriptedOperator(
            plant, frame, [Waypoint(RigidTransform()), Waypoint(RigidTransform(), duration_s=-1.0)]
        )
    with pytest.raises(ValueError, match="max_force"):
        ScriptedOperator(plant, frame, [], params=OperatorParams(max_force=float("nan")))
    with pytest.raises(TypeError, match="Waypoint"):
        ScriptedOperator(plant, frame, [RigidTransform()])


def test_impedance_controller_reaches_fixed_pose_within_limits():
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.primitives import LogVectorOutput

    from drake_teleop.control.impedance import (
        CartesianImpedanceController,
        ImpedanceGains,
    )
    from drake_teleop.robots.panda import (
        PANDA_TAU_MAX,
        add_panda,
    )

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap"), builder
    )
    panda = add_panda(plant, name_prefix="test")
    plant.Finalize()
    # The paper's remote gains, with the joint friction our model lacks (see the class doc).
    ctrl = builder.AddSystem(
        CartesianImpedanceController(
            plant, panda.arm, panda.end_effector_frame, gains=ImpedanceGains(), joint_damping=1.0
        )
    )
    builder.Connect(plant.get_state_output_port(panda.arm), ctrl.GetInputPort("arm_state"))
    builder.Connect(ctrl.GetOutputPort("actuation"), plant.get_actuation_input_port(panda.arm))
    grip = builder.AddSystem(GripperController())
    builder.Connect(plant.get_state_output_port(panda.hand), grip.GetInputPort("hand_state"))
    builder.Connect(grip.GetOutputPort("actuation"), plant.get_actuation_input_port(panda.hand))
    builder.Connect(
        builder.AddSystem(ConstantVectorSource([0.08])).get_output_port(),
        grip.GetInputPort("width_command"),
    )
    X0 = panda.end_effector_frame.CalcPoseInWorld(plant.CreateDefaultContext())
    Xd = RigidTransform(
        RollPitchYaw(0.1, -0.05, 0.2).ToRotationMatrix().multiply(X0.rotation()),
        X0.translation() + [0.04, -0.05, 0.05],
    )
    pd = np.r_[Xd.translation(), Xd.rotation().ToQuaternion().wxyz()]
    builder.Connect(
        builder.AddSystem(ConstantVectorSource(pd)).get_output_port(),
        ctrl.GetInputPort("desired_pose"),
    )
    builder.Connect(
        builder.AddSystem(ConstantVectorSource(np.zeros(6))).get_output_port(),
        ctrl.GetInputPort("desired_velocity"),
    )
    tau_log = LogVectorOutput(ctrl.GetOutputPort("actuation"), builder, 1e-3)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(2.0)
    ctx = sim.get_context()
    pose = ctrl.GetOutputPort("ee_pose").Eval(ctrl.GetMyContextFromRoot(ctx))
    assert np.linalg.norm(pose[:3] - pd[:3]) < 2e-3
    assert float(quat.angle(pose[3:], pd[3:])) < 0.02
    # The measured pose output agrees with the plant's own kinematics.
    X = panda.end_effector_frame.CalcPoseInWorld(plant.GetMyContextFromRoot(ctx))
    np.testing.assert_allclose(pose[:3], X.translation(), atol=1e-9)
    tau = tau_log.FindLog(ctx).data()
    assert tau.shape[0] == 7
    assert (np.abs(tau) <= PANDA_TAU_MAX[:, None] + 1e-9).all()
    assert np.abs(tau).max() > 1.0  # it did work against gravity


def test_impedance_controller_law_on_fixed_state():
    """At rest with the reference offset by dx, the output is g-compensation + J^T K dx."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import JacobianWrtVariable

    from drake_teleop.control.impedance import (
        CartesianImpedanceController,
        ImpedanceGains,
    )
    from drake_teleop.robots.panda import add_panda

    plant = MultibodyPlant(1e-3)
    panda = add_panda(plant)
    plant.Finalize()
    gains = ImpedanceGains(kp=100.0, kv=10.0, kpr=8.0, kvr=1.0)
    ctrl = CartesianImpedanceController(
        plant, panda.arm, panda.end_effector_frame, gains=gains, nullspace_stiffness=0.0
    )
    ctx = ctrl.CreateDefaultContext()
    pctx = plant.CreateDefaultContext()
    q = panda.q0 + 0.05
    plant.SetPositions(pctx, panda.arm, q)
    ctrl.GetInputPort("arm_state").FixValue(ctx, np.r_[q, np.zeros(7)])
    X = panda.end_effector_frame.CalcPoseInWorld(pctx)
    rot = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), 0.2)
    qd = quat.multiply(rot, X.rotation().ToQuaternion().wxyz())
    ctrl.GetInputPort("desired_pose").FixValue(ctx, np.r_[X.translation() + [0.01, 0, 0], qd])
    ctrl.GetInputPort("desired_velocity").FixValue(ctx, np.zeros(6))
    tau = ctrl.GetOutputPort("actuation").Eval(ctx)
    J = plant.CalcJacobianSpatialVelocity(
        pctx,
        JacobianWrtVariable.kV,
        panda.end_effector_frame,
        np.zeros(3),
        plant.world_frame(),
        plant.world_frame(),
    )[:, :7]
    # The paper's log: half of 0.2 rad about z.
    f = np.r_[0.0, 0.0, 8.0 * 0.1, 100.0 * 0.01, 0.0, 0.0]
    expected = -plant.CalcGravityGeneralizedForces(pctx)[:7] + J.T @ f
    np.testing.assert_allclose(tau, expected, atol=1e-6)
    ee = ctrl.GetOutputPort("ee_pose").Eval(ctx)
    np.testing.assert_allclose(ee[:3], X.translation(), atol=1e-12)
    with pytest.raises(ValueError, match="kp"):
        CartesianImpedanceController(
            plant, panda.arm, panda.end_effector_frame, gains=ImpedanceGains(kp=-1.0)
        )
    with pytest.raises(ValueError, match="q_nominal"):
        CartesianImpedanceController(
            plant, panda.arm, panda.end_effector_frame, q_nominal=np.zeros(6)
        )


def test_impedance_controller_velocity_terms_and_saturation():
    """Moving arm: ``tau = C v - tau_g + J^T [K_vr (w_d - w); K_v (v_d - v)]``; a far
    reference saturates each joint at the model's limit (87 Nm joints 1-4, 12 Nm 5-7)."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import JacobianWrtVariable

    from drake_teleop.control.impedance import (
        CartesianImpedanceController,
        ImpedanceGains,
    )
    from drake_teleop.robots.panda import (
        PANDA_TAU_MAX,
        add_panda,
    )

    plant = MultibodyPlant(1e-3)
    panda = add_panda(plant)
    plant.Finalize()
    rng = np.random.default_rng(11)
    q, v = panda.q0 + 0.05, rng.normal(scale=0.3, size=7)
    pctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pctx, panda.arm, np.r_[q, v])
    X = panda.end_effector_frame.CalcPoseInWorld(pctx)
    frame, world = panda.end_effector_frame, plant.world_frame()
    J = plant.CalcJacobianSpatialVelocity(
        pctx, JacobianWrtVariable.kV, frame, np.zeros(3), world, world
    )[:, :7]
    comp = (plant.CalcBiasTerm(pctx) - plant.CalcGravityGeneralizedForces(pctx))[:7]
    assert np.abs(plant.CalcBiasTerm(pctx)[:7]).max() > 1e-3  # the Coriolis terms matter
    pose = np.r_[X.translation(), X.rotation().ToQuaternion().wxyz()]
    Vd = rng.normal(scale=0.2, size=6)

    def actuation(gains, pose_d):
        # The public signature: gains is the fourth positional argument.
        ctrl = CartesianImpedanceController(plant, panda.arm, frame, gains, nullspace_stiffness=0.0)
        ctx = ctrl.CreateDefaultContext()
        ctrl.GetInputPort("arm_state").FixValue(ctx, np.r_[q, v])
        ctrl.GetInputPort("desired_pose").FixValue(ctx, pose_d)
        ctrl.GetInputPort("desired_velocity").FixValue(ctx, Vd)
        np.testing.assert_allclose(ctrl.GetOutputPort("ee_velocity").Eval(ctx), J @ v, atol=1e-12)
        np.testing.assert_array_equal(ctrl.torque_limits, PANDA_TAU_MAX)
        return ctrl.GetOutputPort("actuation").Eval(ctx)

    gains = ImpedanceGains(kp=100.0, kv=10.0, kpr=8.0, kvr=1.0)
    dV = Vd - J @ v
    f = np.r_[gains.kvr * dV[:3], gains.kv * dV[3:]]  # the pose error is zero
    np.testing.assert_allclose(actuation(gains, pose), comp + J.T @ f, atol=1e-6)

    stiff = ImpedanceGains(kp=5000.0, kv=0.0, kpr=0.0, kvr=0.0)
    far = pose.copy()
    far[:3] += [0.3, -0.3, 0.3]
    raw = comp + J.T @ np.r_[0.0, 0.0, 0.0, stiff.kp * (far[:3] - pose[:3])]
    assert (np.abs(raw) > PANDA_TAU_MAX).sum() >= 2  # the law asks for more than allowed
    np.testing.assert_allclose(
        actuation(stiff, far), np.clip(raw, -PANDA_TAU_MAX, PANDA_TAU_MAX), atol=1e-6
    )


def test_impedance_nullspace_posture_term_stays_in_the_null_space():
    """Off the nominal posture with no Cartesian error, the extra torque is non-zero but
    projected by ``N^T = I - J^T (J J^T)^-1 J``: ``J tau_null = 0``."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import JacobianWrtVariable

    from drake_teleop.control.impedance import CartesianImpedanceController
    from drake_teleop.robots.panda import add_panda

    plant = MultibodyPlant(1e-3)
    panda = add_panda(plant)
    plant.Finalize()
    frame, world = panda.end_effector_frame, plant.world_frame()
    ctrl = CartesianImpedanceController(plant, panda.arm, frame, nullspace_stiffness=5.0)
    q = panda.q0 + np.array([0.2, -0.1, 0.3, 0.1, -0.2, 0.1, 0.3])
    pctx = plant.CreateDefaultContext()
    plant.SetPositions(pctx, panda.arm, q)
    X = frame.CalcPoseInWorld(pctx)
    ctx = ctrl.CreateDefaultContext()
    ctrl.GetInputPort("arm_state").FixValue(ctx, np.r_[q, np.zeros(7)])
    ctrl.GetInputPort("desired_pose").FixValue(
        ctx, np.r_[X.translation(), X.rotation().ToQuaternion().wxyz()]
    )
    ctrl.GetInputPort("desired_velocity").FixValue(ctx, np.zeros(6))
    tau_null = (
        ctrl.GetOutputPort("actuation").Eval(ctx) + plant.CalcGravityGeneralizedForces(pctx)[:7]
    )
    J = plant.CalcJacobianSpatialVelocity(
        pctx, JacobianWrtVariable.kV, frame, np.zeros(3), world, world
    )[:, :7]
    tau0 = 5.0 * (panda.q0 - q)
    assert np.linalg.norm(tau_null) > 0.1 * np.linalg.norm(tau0)  # the posture spring acts
    assert np.linalg.norm(J @ tau_null) < 1e-4 * np.linalg.norm(tau0)  # ...only in null(J)
    # And it is exactly the projection of the posture spring.
    N_T = np.eye(7) - J.T @ np.linalg.solve(J @ J.T, J)
    np.testing.assert_allclose(tau_null, N_T @ tau0, atol=1e-5)


def test_scripted_operator_hand_target_is_minimum_jerk():
    goal = RigidTransform(RollPitchYaw(0.0, 0.0, 0.8), [0.2, -0.1, 0.05])
    diagram, plant, body, op = _floating_body_scene([Waypoint(goal, duration_s=1.0)])
    sim = Simulator(diagram)
    op_ctx = op.GetMyContextFromRoot(sim.get_mutable_context())
    sim.Initialize()
    for t in (0.25, 0.5, 0.8):
        sim.AdvanceTo(t)
        s = 10 * t**3 - 15 * t**4 + 6 * t**5  # minimum-jerk profile, from the start pose
        target = op.GetOutputPort("hand_target").Eval(op_ctx)
        np.testing.assert_allclose(target[:3], s * goal.translation(), atol=1e-12)
        yaw = 2 * np.arctan2(target[6], target[3])  # a rotation about z from the identity
        assert yaw == pytest.approx(0.8 * s, abs=1e-12)
