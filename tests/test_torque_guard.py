"""TorqueGuard: the joint-limit walls and the torque-rate limit, in a stepped simulation."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from drake_teleop.control.torque_guard import TorqueGuard

LO, HI = np.array([-1.0, -2.0, -3.0]), np.array([1.0, 2.0, 3.0])
TAU_MAX = np.array([10.0, 10.0, 10.0])


def _guard(rate_limit, margin):
    """A 1 kHz guard on the 3-joint test arm (walls 50 Nm/rad, 2 Nm s/rad)."""
    return TorqueGuard(
        1e-3, LO, HI, TAU_MAX, rate_limit=rate_limit, margin=margin, stiffness=50.0, damping=2.0
    )


def _guard_output(tau, x, *, rate_limit=np.inf, margin=0.1, steps=0):
    """The guard's output for constant inputs, after ``steps`` 1 ms steps (and its log)."""
    b = DiagramBuilder()
    g = b.AddSystem(_guard(rate_limit, margin))
    tau_src = b.AddSystem(ConstantVectorSource(np.asarray(tau, float)))
    x_src = b.AddSystem(ConstantVectorSource(np.asarray(x, float)))
    b.Connect(tau_src.get_output_port(), g.GetInputPort("actuation"))
    b.Connect(x_src.get_output_port(), g.GetInputPort("arm_state"))
    log = b.AddSystem(VectorLogSink(3, 1e-3))
    b.Connect(g.GetOutputPort("guarded_actuation"), log.get_input_port())
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(steps * 1e-3)
    ctx = sim.get_context()
    out = g.GetOutputPort("guarded_actuation").Eval(g.GetMyContextFromRoot(ctx))
    return out, log.FindLog(ctx).data()


def test_outside_the_zones_the_command_passes_unchanged():
    tau = [3.0, -25.0, 0.5]  # even above the torque limit: the controller saturates, not this
    out, _ = _guard_output(tau, [0.0, 1.85, -2.85, 0.3, 0.0, 0.0])
    np.testing.assert_array_equal(out, tau)


def test_a_joint_in_a_wall_zone_is_pushed_back_and_all_are_clipped():
    # Joint 0 is 0.05 into the upper zone (1.0 - 0.1 = 0.9) moving up at 0.3 rad/s;
    # joint 2 0.02 into the lower one (-3 + 0.1 = -2.9) moving down at 1 rad/s.
    x = [0.95, 0.0, -2.92, 0.3, 0.4, -1.0]
    out, _ = _guard_output([1.0, 12.0, 0.0], x)
    expected = [
        1.0 - 50.0 * 0.05 - 2.0 * 0.3,  # -2.1
        10.0,  # no wall, but clipped to the limit once a wall acts
        0.0 - 50.0 * (-0.02) - 2.0 * (-1.0),  # 3.0
    ]
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)


def test_the_first_step_is_not_rate_limited():
    # No previous torque yet: a 5 Nm command passes at once, and stays.
    _, data = _guard_output([5.0, -5.0, 0.0], [0.0] * 6, rate_limit=1000.0, steps=8)
    np.testing.assert_array_equal(data[:, :7], np.tile([[5.0], [-5.0], [0.0]], 7))


@pytest.mark.parametrize("rate_limit", [1000.0, 250.0])
def test_the_rate_limit_bounds_each_step_of_a_changing_command(rate_limit):
    from pydrake.systems.primitives import Sine

    b = DiagramBuilder()
    g = b.AddSystem(_guard(rate_limit, 0.1))
    # 12 Nm at 20 Hz: up to 1508 Nm/s, above both limits.
    src = b.AddSystem(Sine(np.full(3, 12.0), np.full(3, 2 * np.pi * 20), np.zeros(3)))
    x_src = b.AddSystem(ConstantVectorSource(np.zeros(6)))
    b.Connect(src.get_output_port(0), g.GetInputPort("actuation"))
    b.Connect(x_src.get_output_port(), g.GetInputPort("arm_state"))
    log = b.AddSystem(VectorLogSink(3, 1e-3))
    b.Connect(g.GetOutputPort("guarded_actuation"), log.get_input_port())
    cmd = b.AddSystem(VectorLogSink(3, 1e-3))
    b.Connect(src.get_output_port(0), cmd.get_input_port())
    sim = Simulator(b.Build())
    sim.AdvanceTo(0.2)
    out = log.FindLog(sim.get_context()).data()
    steps = np.abs(np.diff(out, axis=1))
    assert steps.max() <= rate_limit * 1e-3 + 1e-12
    # It binds: the command itself moves faster than the limit allows.
    commanded = cmd.FindLog(sim.get_context()).data()
    assert np.abs(np.diff(commanded, axis=1)).max() > rate_limit * 1e-3 * 1.2
