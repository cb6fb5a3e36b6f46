"""Cameras for a recording: Drake ``RgbdSensor`` s rendered with the VTK engine.

A scene camera per side looks at a point of that side's world from the front, above and
to the side; a wrist camera rides on the remote hand, looking along its approach axis.
VTK renders without a display (an offscreen OpenGL context), so this works headless.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.sensors import CameraInfo, RgbdSensor

__all__ = [
    "RENDERER_NAME",
    "SCENE_CAMERA_OFFSET",
    "WRIST_CAMERA_POSE",
    "AddRecordingCamera",
    "look_at",
]

#: The SceneGraph renderer the recording cameras use.
RENDERER_NAME = "drake_teleop_recording_vtk"

#: Where a scene camera stands relative to the point it looks at (world frame, m): in
#: front (+x, the robot faces +x), to the side and above, so that the arm does not hide
#: the valves.
SCENE_CAMERA_OFFSET = np.array([0.55, -0.5, 0.45])

#: The wrist camera in the end-effector frame E (Panda hand: z out between the fingers,
#: which close along y): 7 cm off the hand's face and 6 cm behind E, looking along z
#: tilted 15 degrees toward the fingertips.
WRIST_CAMERA_POSE = RigidTransform(
    RotationMatrix.MakeYRotation(np.deg2rad(-15.0)), [0.07, 0.0, -0.06]
)


def look_at(eye, target) -> RigidTransform:
    """The pose of a camera at ``eye`` looking at ``target`` with the world's z up in the
    image (Drake's camera frame: z forward, x right, y down)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:  # looking straight down: any right will do
        x = np.array([0.0, -1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), eye)


def _ensure_renderer(scene_graph) -> None:
    if not scene_graph.HasRenderer(RENDERER_NAME):
        scene_graph.AddRenderer(RENDERER_NAME, MakeRenderEngineVtk(RenderEngineVtkParams()))


def AddRecordingCamera(
    builder,
    scene_graph,
    *,
    parent_frame_id,
    X_PC: RigidTransform,
    width: int,
    height: int,
    fov_y_deg: float,
    name: str,
) -> RgbdSensor:
    """Adds an ``RgbdSensor`` named ``name`` on ``scene_graph``'s VTK renderer
    (:data:`RENDERER_NAME`, added once per SceneGraph) and connects its query input.

    Args:
        parent_frame_id: the SceneGraph frame it is fixed to (``world_frame_id()`` or a
            body's, ``plant.GetBodyFrameIdOrThrow``).
        X_PC: its pose in that frame (z forward, x right, y down).
        width, height, fov_y_deg: the image.

    Returns:
        The sensor; its ``color_image_output_port`` renders when evaluated, so a recorder
        that reads it at its own rate is the only cost.
    """
    _ensure_renderer(scene_graph)
    core = RenderCameraCore(
        RENDERER_NAME,
        CameraInfo(width=width, height=height, fov_y=np.deg2rad(fov_y_deg)),
        ClippingRange(0.01, 10.0),
        RigidTransform(),
    )
    sensor = RgbdSensor(
        parent_id=parent_frame_id,
        X_PB=X_PC,
        color_camera=ColorRenderCamera(core, False),
        depth_camera=DepthRenderCamera(core, DepthRange(0.02, 9.0)),
    )
    sensor.set_name(name)
    builder.AddSystem(sensor)
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor
