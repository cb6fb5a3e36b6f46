"""A LeafSystem that evaluates a motion mapping on an end effector's pose and velocity."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drake_teleop.mappings.base import Mapping

_DIRECTIONS = ("forward", "backward")


@dataclass(frozen=True)
class MappingEvalStats:
    """Timing of one context's mapping evaluations (see :meth:`PoseMappingSystem.eval_stats`).

    Attributes:
        eval_count: number of mapping evaluations so far.
        total_eval_time_s: summed wall-clock time of all evaluations.
        last_eval_time_s: wall-clock time of the latest evaluation (NaN before any).
    """

    eval_count: int = 0
    total_eval_time_s: float = 0.0
    last_eval_time_s: float = float("nan")

    @property
    def mean_eval_time_ms(self) -> float:
        """Mean wall-clock time per evaluation in milliseconds (NaN before any)."""
        if not self.eval_count:
            return float("nan")
        return 1e3 * self.total_eval_time_s / self.eval_count


class _TimingAccumulator:
    """The mutable counters behind :class:`MappingEvalStats`, one per context."""

    __slots__ = ("count", "total_s", "last_s")

    def __init__(self):
        self.count, self.total_s, self.last_s = 0, 0.0, float("nan")


class PoseMappingSystem(LeafSystem):
    """Maps one side's end effector pose and twist to the other side's desired ones.

    ``direction="forward"`` evaluates the local -> remote mapping (``phi_x``, ``g`` and
    their velocity map ``J``, ``W``); ``"backward"`` evaluates its inverse. Both outputs come
    from one cache entry, so the mapping runs once per change of the inputs; in the
    bilateral diagram a 100 Hz zero-order hold samples the outputs, so the mapping is
    evaluated at 100 Hz.

    .. pydrake_system::

        name: PoseMappingSystem
        input_ports:
        - ee_pose
        - ee_velocity
        output_ports:
        - desired_pose
        - desired_velocity

    A mapping evaluation that raises gives NaN outputs (a fault, for a
    :class:`~drake_teleop.link.safety.MappingFaultGuard` to catch) rather than an
    exception out of the simulation.

    Ports (see :mod:`drake_teleop.teleop` for the conventions):
        ee_pose (7): measured ``[p_WE, q_WE]`` of this side.
        ee_velocity (6): measured ``[w_WE_W, v_WE_W]`` of this side.
        desired_pose (7): the mapped pose for the other side.
        desired_velocity (6): the mapped spatial velocity for the other side.

    With ``mapping_input=True`` it also has an abstract input port ``mapping`` (a
    ``Mapping``, e.g. a :class:`~drake_teleop.refit.mapping_updater.MappingUpdater`'s
    output) and evaluates the mapping found there instead of ``mapping``.

    Each context counts and times its own evaluations (:meth:`eval_stats`); two
    simulators of one diagram keep separate statistics.

    Args:
        mapping: a 3D :class:`~drake_teleop.mappings.base.Mapping` (with ``mapping_input``
            the one the input port starts from).
        direction: ``"forward"`` (local -> remote) or ``"backward"`` (remote -> local).
        mapping_input: declare the ``mapping`` input port.
    """

    def __init__(self, mapping: Mapping, *, direction: str = "forward", mapping_input=False):
        super().__init__()
        if not isinstance(mapping, Mapping):
            raise TypeError(f"mapping must be a drake_teleop Mapping, got {type(mapping).__name__}")
        if mapping.dim != 3:
            raise ValueError(f"PoseMappingSystem needs a 3D mapping; got a {mapping.dim}D one")
        if direction not in _DIRECTIONS:
            raise ValueError(f"direction must be one of {_DIRECTIONS}, got {direction!r}")
        self._mapping = mapping
        self._direction = direction
        self._forward = direction == "forward"
        # Pose and twist in one call: they share the network passes (NN) or the inversion.
        self._fn = (
            mapping.forward_with_velocity if self._forward else mapping.backward_with_velocity
        )
        self._pose_in = self.DeclareVectorInputPort("ee_pose", 7)
        self._vel_in = self.DeclareVectorInputPort("ee_velocity", 6)
        self._mapping_in = None
        prerequisites = {self._pose_in.ticket(), self._vel_in.ticket()}
        if mapping_input:
            self._mapping_in = self.DeclareAbstractInputPort("mapping", AbstractValue.Make(mapping))
            prerequisites.add(self._mapping_in.ticket())
        # One 13-vector [pose (7), spatial velocity (6)] shared by both outputs.
        self._cache = self.DeclareCacheEntry(
            description="mapped pose and velocity",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(13)), calc=self._calc_mapped
            ),
            prerequisites_of_calc=prerequisites,
        )
        # Per-context timing counters: a cache entry that depends on nothing is computed
        # once and never invalidated (Drake's idiom for per-context scratch data); the
        # mapping's calc above adds to it.
        self._timing = self.DeclareCacheEntry(
            description="mapping evaluation timing",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(_TimingAccumulator()),
                calc=lambda context, value: None,
            ),
            prerequisites_of_calc={self.nothing_ticket()},
        )
        tickets = {self._cache.ticket()}
        self._pose_out = self.DeclareVectorOutputPort(
            "desired_pose", BasicVector(7), self._calc_pose, prerequisites_of_calc=tickets
        )
        self._vel_out = self.DeclareVectorOutputPort(
            "desired_velocity", BasicVector(6), self._calc_velocity, prerequisites_of_calc=tickets
        )

    @property
    def mapping(self) -> Mapping:
        return self._mapping

    @property
    def direction(self) -> str:
        return self._direction

    def eval_stats(self, context) -> MappingEvalStats:
        """The evaluation count and timing so far in ``context`` (this system's context).

        Reading them does not evaluate the mapping.
        """
        acc = self._timing.Eval(context)
        return MappingEvalStats(acc.count, acc.total_s, acc.last_s)

    def reset_timing(self, context) -> None:
        """Forget ``context``'s timing statistics (e.g. after a warm-up)."""
        acc = self._timing.Eval(context)
        acc.count, acc.total_s, acc.last_s = 0, 0.0, float("nan")

    def _calc_mapped(self, context, value) -> None:
        pose = self._pose_in.Eval(context)
        vel = self._vel_in.Eval(context)
        t0 = time.perf_counter()
        p, q = pose[:3], pose[3:]
        fn = self._fn
        if self._mapping_in is not None:
            m = self._mapping_in.Eval(context)
            fn = m.forward_with_velocity if self._forward else m.backward_with_velocity
        try:
            p2, q2, v2, w2 = fn(p, q, vel[3:], vel[:3])
        except Exception:  # noqa: BLE001 - any failure of the mapping is a fault
            # A mapping that raises must not stop the loop: NaN marks the fault, and a
            # MappingFaultGuard downstream holds the last valid output instead.
            p2 = v2 = w2 = np.full(3, np.nan)
            q2 = np.full(4, np.nan)
        dt = time.perf_counter() - t0
        out = value.get_mutable_value()
        out[:3] = p2
        out[3:7] = q2
        out[7:10] = w2
        out[10:13] = v2
        acc = self._timing.Eval(context)
        acc.last_s = dt
        acc.count += 1
        acc.total_s += dt

    def _calc_pose(self, context, output) -> None:
        output.SetFromVector(self._cache.Eval(context)[:7])

    def _calc_velocity(self, context, output) -> None:
        output.SetFromVector(self._cache.Eval(context)[7:])
