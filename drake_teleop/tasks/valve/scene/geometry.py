"""Geometry of a valve scene: where its blocks, valves and grasps are, as transforms and
as the mapping's fit data.

Frames as in :mod:`~drake_teleop.tasks.valve.scene.config`: ``W`` a side's world,
``K`` its block, ``V`` a valve, ``G`` the end effector at a grasp.
"""

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.poses import Poses
from drake_teleop.tasks.valve.scene.config import (
    ValveSceneConfig,
    ValveSideConfig,
)
from drake_teleop.world.moving_box import box_transform
from drake_teleop.world.valve_model import valve_grasp_pose
from drake_teleop.world.world_config import (
    BoxConfig,
    BoxMoveConfig,
    MovingBoxConfig,
)

__all__ = [
    "base_transform",
    "block_transform",
    "cube_grid",
    "fit_poses",
    "grasp_poses",
    "grasp_transforms",
    "handle_end_transforms",
    "moving_box_config",
    "transforms_to_poses",
    "valve_transforms",
]


def moving_box_config(scene: ValveSceneConfig, side: str):
    """The :class:`~drake_teleop.world.world_config.MovingBoxConfig` of ``side``'s
    block (its events as moves, in time order), or ``None`` without events."""
    events = sorted((e for e in scene.events if e.side == side), key=lambda e: e.time_s)
    if not events:
        return None
    sc = _side(scene, side)
    block = PoseConfig(list(sc.block.xyz), list(sc.block.rpy_deg))
    moves = [
        BoxMoveConfig(
            time_s=e.time_s,
            duration_s=e.duration_s,
            xyz=list(e.block.xyz),
            yaw_deg=e.block.rpy_deg[2],
        )
        for e in events
    ]
    return MovingBoxConfig(box=BoxConfig(size=list(sc.block_size), pose=block), moves=moves)


def block_transform(scene: ValveSceneConfig, side: str, t: float | None = None):
    """``X_WK``: the block of ``side`` at time ``t`` (``None``: at the start)."""
    mb = None if t is None else moving_box_config(scene, side)
    if mb is None:
        return _side(scene, side).block.transform()
    return box_transform(mb, t)


def valve_transforms(scene: ValveSceneConfig, side: str, t: float | None = None) -> list:
    """``X_WV`` for each valve on ``side`` (at time ``t``; ``None``: at the start)."""
    sc = _side(scene, side)

    X_WK = block_transform(scene, side, t)
    return [
        X_WK.multiply(v.transform()).multiply(
            RigidTransform(RotationMatrix.MakeZRotation(np.deg2rad(v.handle_deg)), np.zeros(3))
        )
        for v in sc.valves
    ]


def _side(scene: ValveSceneConfig, side: str) -> ValveSideConfig:
    if side not in ("local", "remote"):
        raise ValueError(f"side must be 'local' or 'remote', got {side!r}")
    return getattr(scene, side)


def grasp_transforms(
    scene: ValveSceneConfig, side: str, angle_rad: float = 0.0, t: float | None = None
) -> list:
    """``X_WG`` of the grasp of each valve on ``side`` (handle at ``angle_rad``; blocks
    as at time ``t``, ``None``: at the start).

    The tool centre point on the valve axis at the bar's centre, the tool pointing into the
    valve and the fingers closing across the bar
    (``drake_teleop.world.valve_model.valve_grasp_pose``).
    """
    return [
        valve_grasp_pose(X_WV, scene.valve, angle_rad) for X_WV in valve_transforms(scene, side, t)
    ]


def transforms_to_poses(transforms) -> Poses:
    """A list of ``RigidTransform`` -> ``Poses`` (positions, wxyz quaternions)."""
    p = np.array([X.translation() for X in transforms])
    q = np.array([X.rotation().ToQuaternion().wxyz() for X in transforms])
    return Poses(p, quat.normalize(q))


def grasp_poses(scene: ValveSceneConfig) -> tuple[Poses, Poses]:
    """The mapping's fit data: local and remote grasp poses, one per valve (``N_s = 1``)."""
    return (
        transforms_to_poses(grasp_transforms(scene, "local")),
        transforms_to_poses(grasp_transforms(scene, "remote")),
    )


def handle_end_transforms(scene: ValveSceneConfig, side: str, angle_rad: float = 0.0) -> list:
    """For each valve on ``side``, the two ends of the handle bar (at ``angle_rad``) as
    poses with the grasp's orientation: ``[X_WE+, X_WE-]`` per valve."""

    half = 0.5 * scene.valve.handle_length
    out = []
    for X_WG in grasp_transforms(scene, side, angle_rad):
        # G's x is the bar's direction (R_VG = Rz(angle) Ry(pi) maps V's x to -G's x).
        out.append([X_WG.multiply(RigidTransform([s * half, 0.0, 0.0])) for s in (1.0, -1.0)])
    return out


def fit_poses(scene: ValveSceneConfig) -> tuple[Poses, Poses]:
    """The mapping's fit data: each valve's points (``scene.fit_points``: the grasp pose,
    or the grasp and both handle ends), then the via-points (orientation weight 0).

    The first ``len(valves)`` points are always the grasps, in valve order.
    """
    parts = {}
    for side in ("local", "remote"):
        poses = [transforms_to_poses(grasp_transforms(scene, side))]
        if scene.fit_points == "axis_and_handle_ends":
            ends = handle_end_transforms(scene, side)
            poses.append(transforms_to_poses([X for pair in ends for X in pair]))
        if scene.via_points:
            p = np.array([getattr(v, side) for v in scene.via_points], dtype=float)
            poses.append(Poses(p, orientation_weights=np.zeros(len(p))))
        parts[side] = Poses.concatenate(*poses)
    return parts["local"], parts["remote"]


def base_transform(scene: ValveSceneConfig):
    """``X_WrWl``: the rigid transform from local world to remote world that keeps the
    end effector's pose relative to its robot base (the direct mapping)."""
    return scene.remote.base.transform().multiply(scene.local.base.transform().inverse())


def cube_grid(center, half_size: float = 0.2, n: int = 5) -> np.ndarray:
    """Points on the edges of a cube grid (``n`` per side): the local grid of Fig. 6.

    Returns:
        ``(L, K, 3)``: ``L`` grid lines of ``K`` points each.
    """
    c = np.asarray(center, dtype=float)
    t = np.linspace(-half_size, half_size, n)
    s = np.linspace(-half_size, half_size, 4 * n)
    lines = []
    for a in range(3):
        b, d = [k for k in range(3) if k != a]
        for u in t:
            for w in t:
                pts = np.zeros((len(s), 3))
                pts[:, a] = s
                pts[:, b] = u
                pts[:, d] = w
                lines.append(pts + c)
    return np.array(lines)
