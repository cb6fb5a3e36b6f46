"""A Meshcat replay of several worlds in one animation."""

from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject, Role
from pydrake.systems.framework import LeafSystem, ValueProducer


class ReplayRecorder(LeafSystem):
    """Records both worlds' illustration frames into one ``MeshcatAnimation``.

    Drake's ``MeshcatVisualizer`` keeps one animation per visualizer and publishing a
    recording replaces the previous one, so two worlds cannot share a replay that way.
    This system writes the poses of both scene graphs' frames under the paths the
    visualizers draw them at (``drake/<side>/<frame name with '::' as '/'>``).

    .. pydrake_system::

        name: ReplayRecorder
        input_ports:
        - local_query
        - remote_query

    Ports:
        local_query, remote_query: the two SceneGraphs' query objects.

    The list of frames to record is a cache entry of each context; the animation is the
    recorder's output (like ``MeshcatVisualizer``'s ``Meshcat``), so contexts that record
    through one recorder write into the same animation.

    Args:
        animation: the ``MeshcatAnimation`` to fill.
        period: recording period (s); default one animation frame.
    """

    def __init__(self, animation, period: float | None = None):
        super().__init__()
        self._animation = animation
        self._ports = {
            side: self.DeclareAbstractInputPort(f"{side}_query", _query_value())
            for side in ("local", "remote")
        }
        # Which frames to record, under which paths: from the query objects' inspectors,
        # so it follows the ports (recomputed at each recording, a few dozen frames at
        # 25 Hz).
        self._frames = self.DeclareCacheEntry(
            description="recorded frames and their Meshcat paths",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make({}), calc=self._calc_frames
            ),
            prerequisites_of_calc={p.ticket() for p in self._ports.values()},
        )
        period = period or 1.0 / animation.frames_per_second()
        self.DeclarePeriodicPublishEvent(period, 0.0, self._record)

    def paths(self, context) -> list[str]:
        """The Meshcat paths this recorder animates (``context`` is this system's)."""
        return [p for frames in self._frames.Eval(context).values() for _, p in frames]

    def _calc_frames(self, context, value) -> None:
        frames = {}
        for side, port in self._ports.items():
            inspector = port.Eval(context).inspector()
            world = inspector.world_frame_id()
            frames[side] = [
                (f, f"drake/{side}/" + inspector.GetName(f).replace("::", "/"))
                for f in inspector.GetAllFrameIds()
                if f != world and inspector.NumGeometriesForFrameWithRole(f, Role.kIllustration)
            ]
        value.set_value(frames)

    def _record(self, context):
        frames = self._frames.Eval(context)
        k = self._animation.frame(context.get_time())
        for side, port in self._ports.items():
            query = port.Eval(context)
            for frame_id, path in frames[side]:
                self._animation.SetTransform(k, path, query.GetPoseInWorld(frame_id))


def _query_value():
    return AbstractValue.Make(QueryObject())


__all__ = ["ReplayRecorder"]
