"""Splitter: Demultiplexer's values, with outputs that stay cached between input changes."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import Demultiplexer, ZeroOrderHold

from drake_teleop.common.signals import Splitter


class _Counting(LeafSystem):
    """Copies its input (cached on the input alone) and counts its evaluations."""

    def __init__(self):
        super().__init__()
        self.calls = 0
        self._u = self.DeclareVectorInputPort("u", 2)
        self.DeclareVectorOutputPort(
            "y", BasicVector(2), self._calc, prerequisites_of_calc={self._u.ticket()}
        )

    def _calc(self, context, output):
        self.calls += 1
        output.SetFromVector(self._u.Eval(context))


class _Stepper(LeafSystem):
    """A 1 kHz discrete update that reads its input, as a controller does."""

    def __init__(self):
        super().__init__()
        self._u = self.DeclareVectorInputPort("u", 2)
        self.DeclareDiscreteState(2)
        self.DeclarePeriodicDiscreteUpdateEvent(1e-3, 0.0, self._update)

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector(0).SetFromVector(self._u.Eval(context))
        return EventStatus.Succeeded()


def _count(splitter_kind) -> int:
    b = DiagramBuilder()
    # A 100 Hz sample of a fixed 5-vector, split 2 + 3, read at 1 kHz downstream.
    hold = b.AddSystem(ZeroOrderHold(0.01, 5))
    src_value = np.arange(5.0)
    split = b.AddSystem(splitter_kind([2, 3]))
    counting, stepper = b.AddSystem(_Counting()), b.AddSystem(_Stepper())
    b.Connect(hold.get_output_port(), split.get_input_port(0))
    b.Connect(split.get_output_port(0), counting.get_input_port(0))
    b.Connect(counting.get_output_port(0), stepper.get_input_port(0))
    b.ExportInput(hold.get_input_port(), "u")
    d = b.Build()
    sim = Simulator(d)
    d.GetInputPort("u").FixValue(sim.get_mutable_context(), src_value)
    sim.AdvanceTo(1.0)
    return counting.calls


def test_pieces_are_the_inputs_floats():
    s = Splitter([7, 6])
    ctx = s.CreateDefaultContext()
    u = np.random.default_rng(0).normal(size=13)
    s.get_input_port(0).FixValue(ctx, u)
    np.testing.assert_array_equal(s.get_output_port(0).Eval(ctx), u[:7])
    np.testing.assert_array_equal(s.get_output_port(1).Eval(ctx), u[7:])


def test_downstream_is_recomputed_only_when_the_sample_changes():
    # Drake's Demultiplexer outputs depend on time as well: the consumer runs every step.
    assert _count(Demultiplexer) >= 1000
    # The Splitter's depend on the input alone: once per 100 Hz sample (and start-up).
    assert _count(Splitter) <= 105


@pytest.mark.parametrize("sizes", [[], [3, 0], [-1]])
def test_bad_sizes(sizes):
    with pytest.raises(ValueError, match="positive integers"):
        Splitter(sizes)
