"""Where a task's objects and frames are at the start, and the mapping's fit data.

Frames (Drake monogram notation): ``W`` a side's world, ``P`` an object's parent, ``O`` an
object (for a ``valve``, its valve frame: the pose turned by ``handle_deg`` about its z
axis, the handle bar along x at angle 0), ``M`` a frame of a model file, ``F`` a named
frame. The mapping is fitted on the frames named on both sides (:func:`fit_frames`) and
the plan's via-points (:func:`fit_poses`).
"""

from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.poses import Poses
from drake_teleop.tasks.schema.config import (
    EVENT_SIDES,
    TaskConfig,
    TaskError,
    ValveTaskConfig,
    valve_grasp_frame,
)
from drake_teleop.tasks.schema.model_files import inspect_model
from drake_teleop.world.valve_model import valve_grasp_pose

__all__ = ["fit_frames", "fit_poses", "frame_transforms", "object_transforms"]


def object_transforms(task: TaskConfig, side: str) -> dict:
    """``{object name: X_WO}`` on ``side`` at the start (parents followed; a valve's frame
    turned by its ``handle_deg``)."""
    objects = {o.name: o for o in getattr(task, side).objects}
    out: dict = {}

    def resolve(name: str) -> RigidTransform:
        if name not in out:
            o = objects[name]
            X_PO = o.pose.transform()
            X_WO = X_PO if not o.parent else resolve(o.parent).multiply(X_PO)
            if o.model.kind == "valve":
                R = RotationMatrix.MakeZRotation(np.deg2rad(o.model.handle_deg or 0.0))
                X_WO = X_WO.multiply(RigidTransform(R, np.zeros(3)))
            out[name] = X_WO
        return out[name]

    for name in objects:
        resolve(name)
    return out


def frame_transforms(
    task: TaskConfig, side: str, base: Path | None = None, X_WO: dict | None = None
) -> dict:
    """``{frame name: X_WF}`` on ``side``: the named frames, then each valve's
    ``VALVE.grasp`` (its handle at angle 0).

    Args:
        base: the folder ``file`` models' paths start from (a frame given relative to a
            ``model_frame`` needs the model file parsed).
        X_WO: ``{object name: X_WO}``, the objects where they are now (those left out:
            where they start).
    """
    sc = getattr(task, side)
    X_WO = {**object_transforms(task, side), **(X_WO or {})}
    models = {o.name: o for o in sc.objects}
    out, infos = {}, {}
    for f in sc.frames:
        X_OF = f.pose.transform()
        if f.model_frame is not None:
            o = models[f.object]
            if o.name not in infos:  # parsed once per object
                what = f"{side}.objects[{sc.objects.index(o)}].model"
                infos[o.name] = inspect_model(o.model.path, what, base, free=o.kind == "free")
            X_OF = infos[o.name].frame_poses[f.model_frame].multiply(X_OF)
        out[f.name] = X_WO[f.object].multiply(X_OF)
    params = (task.valve or ValveTaskConfig()).params
    for o in sc.objects:
        if o.model.kind == "valve":
            out[valve_grasp_frame(o.name)] = valve_grasp_pose(X_WO[o.name], params)
    return out


def fit_frames(task: TaskConfig) -> list[str]:
    """The frames the mapping is fitted on: those named on both sides, in the local side's
    order (its named frames, then its valves' grasp frames)."""
    names = {s: list(frame_transforms_names(task, s)) for s in EVENT_SIDES}
    remote = set(names["remote"])
    return [n for n in names["local"] if n in remote]


def frame_transforms_names(task: TaskConfig, side: str) -> list[str]:
    """The frame names of ``side`` in :func:`frame_transforms`'s order (no file parsed)."""
    sc = getattr(task, side)
    return [f.name for f in sc.frames] + [
        valve_grasp_frame(o.name) for o in sc.objects if o.model.kind == "valve"
    ]


def _poses(transforms) -> Poses:
    p = np.array([X.translation() for X in transforms], dtype=float).reshape(-1, 3)
    q = np.array([X.rotation().ToQuaternion().wxyz() for X in transforms]).reshape(-1, 4)
    return Poses(p, quat.normalize(q))


def fit_poses(task: TaskConfig, base: Path | None = None) -> tuple[Poses, Poses]:
    """The mapping's fit data ``(local, remote)``: the poses of :func:`fit_frames` on each
    side, then the plan's ``via`` points (orientation weight 0)."""
    names = fit_frames(task)
    parts = {}
    for side in EVENT_SIDES:
        X_WF = frame_transforms(task, side, base)
        poses = [_poses([X_WF[n] for n in names])] if names else []
        via = [getattr(s, side) for s in task.plan if s.step == "via"]
        if via:
            p = np.array(via, dtype=float)
            poses.append(Poses(p, orientation_weights=np.zeros(len(p))))
        if not poses:
            raise TaskError(
                "frames: no frame is named on both sides and the plan has no via step: "
                "the mapping has nothing to be fitted on"
            )
        parts[side] = Poses.concatenate(*poses)
    return parts["local"], parts["remote"]
