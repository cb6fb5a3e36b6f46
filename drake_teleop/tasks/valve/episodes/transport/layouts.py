"""Layouts of the valve block: where a transport moves the remote block (and each valve
on it), drawn by a seeded sampler and kept only where the remote robot reaches; the
grasps a hand path aims at in a layout, and the fit data of a transport's mapping."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
from pydrake.math import RigidTransform

from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.poses import Poses
from drake_teleop.tasks.valve.episodes.transport.source import SourceEpisode, TransportError
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import SceneError, ValveSceneConfig
from drake_teleop.tasks.valve.scene.geometry import base_transform, handle_end_transforms
from drake_teleop.tasks.valve.script import operator_targets

__all__ = [
    "Layout",
    "apply_layout",
    "check_layout",
    "layout_poses",
    "layout_targets",
    "sample_layouts",
]


@dataclasses.dataclass
class Layout:
    """A layout of the valve block: where the remote block stands in its world, and
    optionally where each valve stands on it.

    Attributes:
        xyz: the block's centre (m).
        yaw_deg: its yaw (roll and pitch stay the source block's).
        valve_offsets: per valve ``[dx, dy, dhandle_deg]``: its mount moved in the
            block's x and y (m) and its handle's zero turned, from the source's; empty:
            the valves ride on the block as they were.
    """

    xyz: list[float]
    yaw_deg: float
    valve_offsets: list[list[float]] = dataclasses.field(default_factory=list)


def apply_layout(scene: ValveSceneConfig, layout: Layout) -> ValveSceneConfig:
    """A copy of ``scene`` with its remote block at ``layout`` (valves riding on it, each
    moved on it by the layout's ``valve_offsets``)."""
    out = copy.deepcopy(scene)
    out.remote.block.xyz = [float(v) for v in layout.xyz]
    rpy = list(out.remote.block.rpy_deg)
    out.remote.block.rpy_deg = [rpy[0], rpy[1], float(layout.yaw_deg)]
    if layout.valve_offsets and len(layout.valve_offsets) != len(out.remote.valves):
        raise TransportError(
            f"the layout moves {len(layout.valve_offsets)} valves; the scene has "
            f"{len(out.remote.valves)}"
        )
    for v, (dx, dy, dh) in zip(out.remote.valves, layout.valve_offsets, strict=False):
        v.xyz = [v.xyz[0] + float(dx), v.xyz[1] + float(dy), v.xyz[2]]
        v.handle_deg = v.handle_deg + float(dh)
    return out


def check_layout(src: SourceEpisode, layout: Layout) -> None:
    """Raises ``SceneError`` unless the nominal scene with its block at ``layout`` passes
    the valve scene's checks with the episode's robots."""
    check_scene(apply_layout(src.nominal, layout), src.robots)


def sample_layouts(
    src: SourceEpisode,
    n: int,
    seed: int = 0,
    *,
    xy_range_m: float = 0.08,
    yaw_range_deg: float = 25.0,
    valve_jitter_m: float = 0.0,
    handle_jitter_deg: float = 0.0,
    max_tries: int = 200,
) -> list[Layout]:
    """``n`` layouts of the remote valve block of the episode ``src``, drawn from ``seed``.

    Each is the source block moved by ``U(-xy_range_m, xy_range_m)`` in x and y (z is
    kept: the block stands where it stood) and turned by ``U(-yaw_range_deg,
    yaw_range_deg)`` about the vertical, kept only if the scene passes the valve scene's
    checks (:func:`check_layout`: every grasp in the remote robot's comfortable
    workspace, the valves far enough apart). With ``valve_jitter_m`` or
    ``handle_jitter_deg``, each valve is also moved on the block by ``U(-valve_jitter_m,
    valve_jitter_m)`` in the block's x and y and its handle's zero turned by
    ``U(-handle_jitter_deg, handle_jitter_deg)``: the valves no longer move as one.

    Raises:
        TransportError: fewer than ``n`` layouts passed in ``max_tries * n`` draws.
    """
    rng = np.random.default_rng(seed)
    block = src.scene.remote.block
    out: list[Layout] = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > max_tries * max(n, 1):
            raise TransportError(
                f"only {len(out)} of {n} layouts within the remote robot's reach in "
                f"{tries - 1} draws (--xy-range {xy_range_m}, --yaw-range-deg {yaw_range_deg})"
            )
        d = rng.uniform(-1.0, 1.0, 3)
        layout = Layout(
            xyz=[block.xyz[0] + xy_range_m * d[0], block.xyz[1] + xy_range_m * d[1],
                 block.xyz[2]],
            yaw_deg=float(block.rpy_deg[2] + yaw_range_deg * d[2]),
        )  # fmt: skip
        if valve_jitter_m > 0 or handle_jitter_deg > 0:
            e = rng.uniform(-1.0, 1.0, (len(src.scene.remote.valves), 3))
            scale = np.array([valve_jitter_m, valve_jitter_m, handle_jitter_deg])
            layout.valve_offsets = (e * scale).tolist()
        try:
            check_layout(src, layout)
        except SceneError:
            continue
        out.append(layout)
    return out


def layout_targets(scene: ValveSceneConfig, method: str) -> list:
    """The grasps a hand path of ``method`` aims at, in the local world, one per valve
    (:func:`~drake_teleop.tasks.valve.script.operator_targets`)."""
    return operator_targets(method, scene)


def layout_poses(scene: ValveSceneConfig, method: str) -> Poses:
    """The transport's fit data in the local world: each valve's grasp (as
    :func:`layout_targets`), and the two handle ends when the scene fits on them
    (``fit_points: axis_and_handle_ends``), as the valve runner's fit."""
    transforms = list(layout_targets(scene, method))
    if scene.fit_points == "axis_and_handle_ends":
        side = "remote" if method == "direct" else "local"
        X = base_transform(scene).inverse() if method == "direct" else RigidTransform()
        transforms += [X.multiply(E) for pair in handle_end_transforms(scene, side) for E in pair]
    p = np.array([T.translation() for T in transforms])
    q = np.array([T.rotation().ToQuaternion().wxyz() for T in transforms])
    return Poses(p, quat.normalize(q))
