"""Signal plumbing whose outputs depend on their inputs only."""

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class Splitter(LeafSystem):
    """Splits a vector into consecutive pieces, like Drake's ``Demultiplexer``, but with
    outputs that depend on the input alone.

    Drake's ``Demultiplexer`` declares its outputs with the default prerequisites (every
    source, time included), so in a stepped simulation its outputs, and everything
    downstream of them, are recomputed at every step even when the input is a 100 Hz
    sample that has not changed. Here each output lists only the input, so Drake's cache
    keeps it (and its consumers' caches) between the samples. The values are the input's
    own floats.

    .. pydrake_system::

        name: Splitter
        input_ports:
        - u0
        output_ports:
        - y0
        - ...
        - y(n-1)

    Ports:
        u0 (sum of sizes): the packed vector.
        y0 ... y(n-1) (sizes[i]): its consecutive pieces.

    Args:
        sizes: the pieces' sizes, in order.
    """

    def __init__(self, sizes: Sequence[int]):
        super().__init__()
        sizes = [int(n) for n in sizes]
        if not sizes or min(sizes) < 1:
            raise ValueError(f"Splitter sizes must be positive integers, got {sizes}")
        self._in = self.DeclareVectorInputPort("u0", sum(sizes))
        starts = np.cumsum([0, *sizes])
        for i, (a, b) in enumerate(zip(starts[:-1], starts[1:], strict=True)):
            self.DeclareVectorOutputPort(
                f"y{i}",
                BasicVector(int(b - a)),
                self._make_calc(int(a), int(b)),
                prerequisites_of_calc={self._in.ticket()},
            )

    def _make_calc(self, a: int, b: int):
        def calc(context, output):
            output.SetFromVector(self._in.Eval(context)[a:b])

        return calc


__all__ = ["Splitter"]
