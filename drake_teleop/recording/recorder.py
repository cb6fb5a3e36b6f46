"""The recorder in the diagram: a LeafSystem that samples its inputs by a periodic
publish event, and the scene extension that adds it (and the cameras) to the bilateral
diagram.

Sampling in the diagram, not from the logs afterwards, is what lets a run that is driven
live (``drake-teleop interactive``) record too. The publish event changes no state, so a
recorded run gives the same floats as one that is not.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from drake_teleop.recording.cameras import (
    SCENE_CAMERA_OFFSET,
    WRIST_CAMERA_POSE,
    AddRecordingCamera,
    look_at,
)
from drake_teleop.recording.features import FeatureLayout, image_key, make_layout
from drake_teleop.recording.recording_config import RecordConfig
from drake_teleop.world.world import SceneExtension

__all__ = ["FrameRecorder", "RecordingExtension"]


class FrameRecorder(LeafSystem):
    """Samples vector and image inputs every ``period`` s of simulated time.

    .. pydrake_system::

        name: FrameRecorder
        input_ports:
        - <one per layout signal>
        - <one per camera>

    Every ``period`` (the first at t = 0) it calls ``sink(t, frame)`` with ``frame``
    ``{feature key: float32 vector}`` and ``{image key: (H, W, 3) uint8}``.

    Args:
        layout: the features and the signals that make them.
        period: the sampling period (s).
        sink: called with each frame; a
            :class:`~drake_teleop.recording.dataset.EpisodeWriter` writes it.
    """

    def __init__(self, layout: FeatureLayout, period: float, sink):
        super().__init__()
        self._layout = layout
        self._sink = sink
        self._vectors = {
            key: [self.DeclareVectorInputPort(name, size) for name, size in signals]
            for key, signals in layout.signals.items()
        }
        self._images = {
            image_key(c): self.DeclareAbstractInputPort(c, Value(ImageRgba8U()))
            for c in layout.cameras
        }
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _publish(self, context):
        frame = {
            key: np.concatenate([p.Eval(context) for p in ports]).astype(np.float32)
            for key, ports in self._vectors.items()
        }
        for key, port in self._images.items():
            frame[key] = np.array(port.Eval(context).data[:, :, :3])
        self._sink(context.get_time(), frame)
        return EventStatus.Succeeded()


def _logger_sources(builder, loggers: dict) -> dict:
    """``{logger name: the output port it logs}``, from the builder's connections."""
    by_name = {logger.get_name(): name for name, logger in loggers.items()}
    sources = {}
    for (system, _), (source, index) in builder.connection_map().items():
        name = by_name.get(system.get_name())
        if name is not None:
            sources[name] = source.get_output_port(index)
    return sources


def _frame_of(plant, side: str, frame_name: str):
    """The frame named ``frame_name`` in one of ``side``'s model instances."""
    for i in range(plant.num_model_instances()):
        instance = ModelInstanceIndex(i)
        if plant.GetModelInstanceName(instance).startswith(side) and plant.HasFrameNamed(
            frame_name, instance
        ):
            return plant.GetFrameByName(frame_name, instance)
    return None


class RecordingExtension(SceneExtension):
    """Adds a :class:`FrameRecorder` (and its cameras) to the bilateral diagram.

    The bilateral builder calls :meth:`connect` once per simulated world, after every
    standard system and logger is in the builder: the first call adds everything, for
    both worlds.

    Args:
        config: the rate and the cameras.
        sink: ``sink(t, frame)``, called with each frame.
        joint_names: ``{side: arm joint names}`` (the state's element names).
        look_at: ``{side: world point}`` each scene camera looks at (default: 0.5 m in
            front of the world origin, 0.2 m up).
        wrist_frame: the remote end-effector frame's name (the wrist camera's parent).
        external: ``{signal name: size}`` of signals that come from outside the bilateral
            diagram (e.g. an operator of the caller's, as in the interactive session):
            each is recorded from the diagram's input ``recorder_<name>``, which the
            caller connects.

    Attributes:
        layout: the recording's features (after the diagram is built).
        recorder: the :class:`FrameRecorder` (after the diagram is built).
        cameras: ``{camera name: RgbdSensor}``.
    """

    def __init__(
        self,
        config: RecordConfig,
        sink,
        *,
        joint_names: dict | None = None,
        look_at: dict | None = None,
        wrist_frame: str = "panda_hand_tcp",
        external: dict | None = None,
    ):
        self.config = config
        self.sink = sink
        self.joint_names = joint_names or {}
        self.look_at = look_at or {}
        self.wrist_frame = wrist_frame
        self.external = dict(external or {})
        self.layout: FeatureLayout | None = None
        self.recorder: FrameRecorder | None = None
        self.cameras: dict = {}

    def connect(self, side, builder, plant, loggers) -> None:
        if self.recorder is not None:
            return
        sources = _logger_sources(builder, loggers)
        sizes = {name: port.size() for name, port in sources.items() if port.size() > 0}
        for name, size in self.external.items():
            sizes.setdefault(name, size)
        self._add_cameras(builder)
        cfg = self.config
        self.layout = make_layout(
            sizes,
            joint_names=self.joint_names,
            cameras=tuple(self.cameras),
            image_shape=(cfg.height, cfg.width, 3),
        )
        recorder = FrameRecorder(self.layout, 1.0 / cfg.rate_hz, self.sink)
        recorder.set_name("recorder")
        builder.AddSystem(recorder)
        for signals in self.layout.signals.values():
            for name, _ in signals:
                if name in sources:
                    builder.Connect(sources[name], recorder.GetInputPort(name))
                else:  # fed from outside the diagram (``external``)
                    builder.ExportInput(recorder.GetInputPort(name), f"recorder_{name}")
        for camera, sensor in self.cameras.items():
            builder.Connect(sensor.color_image_output_port(), recorder.GetInputPort(camera))
        self.recorder = recorder

    def _add_cameras(self, builder) -> None:
        cfg = self.config
        kwargs = dict(width=cfg.width, height=cfg.height, fov_y_deg=cfg.fov_y_deg)
        for camera in cfg.camera_names:
            side, kind = camera.split("_", 1)
            if not builder.HasSubsystemNamed(f"{side}_scene_graph"):
                continue  # a robot over LCM: no world to render
            sg = builder.GetMutableSubsystemByName(f"{side}_scene_graph")
            plant = builder.GetMutableSubsystemByName(f"{side}_plant")
            if kind == "scene":
                target = np.asarray(self.look_at.get(side, [0.5, 0.0, 0.2]), float)
                parent, X_PC = sg.world_frame_id(), look_at(target + SCENE_CAMERA_OFFSET, target)
            else:
                frame = _frame_of(plant, side, self.wrist_frame)
                if frame is None:
                    continue
                parent = plant.GetBodyFrameIdOrThrow(frame.body().index())
                X_PC = frame.GetFixedPoseInBodyFrame() @ WRIST_CAMERA_POSE
            self.cameras[camera] = AddRecordingCamera(
                builder, sg, parent_frame_id=parent, X_PC=X_PC, name=f"{camera}_camera", **kwargs
            )
