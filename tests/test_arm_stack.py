"""The fused control stack (control.arm_stack) gives the controller and guard pair's torques."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.control.arm_stack import ArmControlStack
from drake_teleop.control.impedance import CartesianImpedanceController, ImpedanceGains
from drake_teleop.control.torque_guard import TorqueGuard
from drake_teleop.robots import load_robot
from drake_teleop.robots.control_plant import make_control_plant
from drake_teleop.world.world_config import SideConfig

TOL = 1e-9


def _pair_and_stack(robot: str, rate_limit: float):
    side = SideConfig(robot=load_robot(robot), base=PoseConfig(xyz=[0.1, 0.2, 0.7]))
    plant, h = make_control_plant(side, finger_q=0.02)
    law = dict(
        gains=ImpedanceGains(600.0, 20.0, 30.0, 2.0),
        nullspace_stiffness=2.0,
        joint_damping=1.0,
        q_nominal=h.q0,
        torque_limits=h.tau_max,
    )
    guard = dict(
        dt=1e-3,
        q_lower=h.q_min,
        q_upper=h.q_max,
        rate_limit=rate_limit,
        margin=0.1,
        stiffness=50.0,
        damping=2.0,
    )
    b = DiagramBuilder()
    ctrl = b.AddSystem(CartesianImpedanceController(plant, h.arm, h.end_effector_frame, **law))
    g = dict(guard)
    tg = b.AddSystem(
        TorqueGuard(g.pop("dt"), g.pop("q_lower"), g.pop("q_upper"), ctrl.torque_limits, **g)
    )
    b.Connect(ctrl.GetOutputPort("actuation"), tg.GetInputPort("actuation"))
    stack = b.AddSystem(ArmControlStack(plant, h.arm, h.end_effector_frame, guard=guard, **law))
    n = plant.num_velocities(h.arm)
    for name in ("arm_state", "desired_pose", "desired_velocity"):
        port = b.ExportInput(ctrl.GetInputPort(name), name)
        b.ConnectInput(port, stack.GetInputPort(name))
        if name == "arm_state":
            b.ConnectInput(port, tg.GetInputPort(name))
    diagram = b.Build()
    return diagram, ctrl, tg, stack, h, n


@pytest.mark.parametrize("robot", ["panda", "arm6"])
def test_the_stack_gives_the_pairs_outputs_on_random_inputs(robot):
    # No rate limit: each state is its own first step; the walls act near the limits.
    diagram, ctrl, tg, stack, h, n = _pair_and_stack(robot, np.inf)
    ctx = diagram.CreateDefaultContext()
    rng = np.random.default_rng(3)
    walls = 0
    for _ in range(40):
        q = rng.uniform(h.q_min, h.q_max)
        v = rng.normal(size=n)
        quat = rng.normal(size=4)
        pose_d = np.r_[rng.uniform(-0.5, 0.8, 3), quat / np.linalg.norm(quat)]
        diagram.GetInputPort("arm_state").FixValue(ctx, np.r_[q, v])
        diagram.GetInputPort("desired_pose").FixValue(ctx, pose_d)
        diagram.GetInputPort("desired_velocity").FixValue(ctx, rng.normal(size=6))
        c, g, s = (x.GetMyContextFromRoot(ctx) for x in (ctrl, tg, stack))
        tau = ctrl.GetOutputPort("actuation").Eval(c)
        guarded = tg.GetOutputPort("guarded_actuation").Eval(g)
        walls += not np.array_equal(tau, guarded)
        np.testing.assert_allclose(stack.GetOutputPort("actuation").Eval(s), tau, rtol=0, atol=TOL)
        np.testing.assert_allclose(
            stack.GetOutputPort("guarded_actuation").Eval(s), guarded, rtol=0, atol=TOL
        )
        for what in ("ee_pose", "ee_velocity"):
            np.testing.assert_allclose(
                stack.GetOutputPort(what).Eval(s), ctrl.GetOutputPort(what).Eval(c), atol=TOL
            )
    assert walls > 0  # some states were inside a wall's zone
    # A cloned context has its own terms, computed from its own state.
    clone = ctx.Clone()
    diagram.GetInputPort("arm_state").FixValue(clone, np.r_[h.q0, np.ones(n)])
    c, s = ctrl.GetMyContextFromRoot(clone), stack.GetMyContextFromRoot(clone)
    for what in ("actuation", "ee_pose", "ee_velocity"):
        want = ctrl.GetOutputPort(what).Eval(c)
        np.testing.assert_allclose(stack.GetOutputPort(what).Eval(s), want, rtol=0, atol=TOL)


def test_the_stack_rate_limits_as_the_guard():
    diagram, ctrl, tg, stack, h, n = _pair_and_stack("panda", 20.0)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    rng = np.random.default_rng(5)
    diagram.GetInputPort("desired_velocity").FixValue(ctx, np.zeros(6))
    limited = 0
    for k in range(30):
        q = h.q0 + 0.3 * rng.normal(size=n)
        diagram.GetInputPort("arm_state").FixValue(ctx, np.r_[q, rng.normal(size=n)])
        diagram.GetInputPort("desired_pose").FixValue(ctx, [0.5, 0.0, 1.1, 0, 1, 0, 0])
        g, s = tg.GetMyContextFromRoot(ctx), stack.GetMyContextFromRoot(ctx)
        guarded = tg.GetOutputPort("guarded_actuation").Eval(g)
        limited += not np.allclose(
            guarded, ctrl.GetOutputPort("actuation").Eval(ctrl.GetMyContextFromRoot(ctx))
        )
        np.testing.assert_allclose(
            stack.GetOutputPort("guarded_actuation").Eval(s), guarded, rtol=0, atol=TOL
        )
        sim.AdvanceTo((k + 1) * 1e-3)  # both store the torque they output
    assert limited > 10


@pytest.mark.slow
def test_a_fused_trial_gives_the_same_torques():
    from drake_teleop.tasks.valve import fits as valve_fits
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trials as valve_trials
    from drake_teleop.tasks.valve.trial import run_trial

    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    mapping = valve_fits.direct_mapping(valve_trials.perturb_scene(scene, trial))
    logs = {}
    for arm_control in ("systems", "fused"):

        def hook(config, arm_control=arm_control):
            config.arm_control = arm_control

        _, _, logs[arm_control] = run_trial(
            scene, "direct", trial, mapping=mapping, t_max=1.5, config_hook=hook
        )
    names = [
        f"{side}_{what}"
        for side in ("local", "remote")
        for what in ("joint_torque", "arm_state", "ee_pose", "ee_velocity")
    ]
    for name in names:
        a, b = logs["systems"][name], logs["fused"][name]
        assert a.shape == b.shape and a.shape[0] > 100
        np.testing.assert_allclose(b, a, rtol=0, atol=TOL, err_msg=name)
    # The arms moved: the torques are not a constant hold.
    for side in ("local", "remote"):
        assert np.ptp(logs["systems"][f"{side}_joint_torque"], axis=0).max() > 0.1


def test_an_unknown_arm_control_is_refused():
    from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig

    BilateralTeleopConfig(arm_control="fused").validate()
    with pytest.raises(ValueError, match="arm_control must be one of"):
        BilateralTeleopConfig(arm_control="compiled").validate()
