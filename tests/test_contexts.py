"""Two contexts of one bilateral diagram are independent simulations.

Every LeafSystem keeps what a simulation changes (plant contexts for kinematics, script
progress, the script itself, evaluation counters) in its context, so two simulators of
ONE diagram, advanced in turns with different operator scripts, give exactly the logs
each gives alone.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import InitializeParams, Simulator

from drake_teleop.mappings import DirectMapping
from drake_teleop.mappings import quaternion as quat
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.demo import demo_script
from drake_teleop.teleop.handles import logs_to_dict

T_END = 1.5
CHUNK = 0.1


@pytest.fixture(scope="module")
def setup():
    config = BilateralTeleopConfig()
    # A slightly rotated direct mapping, so both reference paths carry a real map.
    mapping = DirectMapping(quat.from_yaw(0.1), [0.02, -0.01, 0.0])
    script_a = demo_script(config)
    # B: a smaller, faster square: other waypoints, timings and gripper commands.
    script_b = demo_script(config, size=0.05, segment_s=0.4)
    return config, mapping, script_a, script_b


def _turns(start=0.0):
    return np.arange(start + CHUNK, T_END + 1e-9, CHUNK)


def _simulator(handles, script=None, context=None):
    if context is not None:
        # A context that is already under way: continue it, do not start it again.
        sim = Simulator(handles.diagram, context)
        sim.Initialize(InitializeParams(suppress_initialization_events=True))
        return sim
    sim = Simulator(handles.diagram)
    ctx = sim.get_mutable_context()
    if script is not None:
        op = handles.operator
        op.set_script(op.GetMyMutableContextFromRoot(ctx), script)
    handles.initialize_holds(ctx)
    sim.Initialize()
    return sim


def _eval_counts(handles, sim):
    ctx = sim.get_context()
    return [
        m.eval_stats(m.GetMyContextFromRoot(ctx)).eval_count
        for m in (handles.forward_mapping, handles.backward_mapping)
    ]


def _assert_same_logs(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].shape == b[k].shape, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def _alone(config, mapping, script):
    """``script`` run to T_END on a diagram of its own, stopping where the turns do."""
    handles = MakeBilateralTeleopDiagram(config, mapping, script=script)
    sim = _simulator(handles)
    for t in _turns():
        sim.AdvanceTo(t)
    op = handles.operator
    return (
        logs_to_dict(handles, sim.get_context()),
        _eval_counts(handles, sim),
        op.waypoint_index(op.GetMyContextFromRoot(sim.get_context())),
    )


@pytest.mark.slow
def test_two_simulators_of_one_diagram_advanced_in_turns_match_running_alone(setup):
    config, mapping, script_a, script_b = setup
    alone_a = _alone(config, mapping, script_a)
    alone_b = _alone(config, mapping, script_b)

    # ONE diagram, built with script A as the operator's default; B's context gets B.
    handles = MakeBilateralTeleopDiagram(config, mapping, script=script_a)
    sim_a = _simulator(handles)
    sim_b = _simulator(handles, script_b)
    op = handles.operator
    assert op.num_waypoints(op.GetMyContextFromRoot(sim_a.get_context())) == len(script_a)
    for t in _turns():
        sim_a.AdvanceTo(t)
        sim_b.AdvanceTo(t)
    for sim, (logs, counts, waypoint) in ((sim_a, alone_a), (sim_b, alone_b)):
        _assert_same_logs(logs_to_dict(handles, sim.get_context()), logs)
        # Each context counted its own mapping evaluations (about 100 Hz x 1.5 s each).
        assert _eval_counts(handles, sim) == counts
        assert counts[0] >= 100 * T_END
        assert op.waypoint_index(op.GetMyContextFromRoot(sim.get_context())) == waypoint

    # The two runs really differ: B's faster script is further along and moved elsewhere.
    logs_a, _, waypoint_a = alone_a
    logs_b, _, waypoint_b = alone_b
    assert waypoint_b > waypoint_a
    gap = np.abs(logs_a["local_ee_pose"][:, :3] - logs_b["local_ee_pose"][:, :3]).max()
    assert gap > 0.02


def test_a_cloned_context_continues_like_the_original(setup):
    config, mapping, _, script_b = setup
    handles = MakeBilateralTeleopDiagram(config, mapping, script=script_b)
    sim = _simulator(handles)
    # Clone between two 1 ms events: a Simulator started on a context stopped exactly at
    # an event time would handle that time's publish events (a log sample) once more.
    t_clone = 0.5 * T_END + 5e-4
    sim.AdvanceTo(t_clone)
    # The clone copies every cache entry too: the controllers' plant contexts and the
    # mappings' counters.
    twin = _simulator(handles, context=sim.get_context().Clone())
    for t in _turns(t_clone):
        twin.AdvanceTo(t)
        sim.AdvanceTo(t)
    _assert_same_logs(
        logs_to_dict(handles, twin.get_context()), logs_to_dict(handles, sim.get_context())
    )
    assert _eval_counts(handles, twin) == _eval_counts(handles, sim)


def test_set_script_rejects_a_bad_waypoint(setup):
    config, mapping, script_a, _ = setup
    handles = MakeBilateralTeleopDiagram(config, mapping, script=script_a)
    op = handles.operator
    ctx = op.CreateDefaultContext()
    with pytest.raises(TypeError, match=r"script\[1\]"):
        op.set_script(ctx, [script_a[0], "not a waypoint"])
    # The context keeps its script after the rejected one.
    assert op.num_waypoints(ctx) == len(script_a)
