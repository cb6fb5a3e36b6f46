"""The 2D toy scene of the paper's Section VI: five objects that move between workspaces.

Each object (circle, triangle, rectangle, star, open container) has a local and a remote
planar pose; the remote one differs by several centimetres and tens of degrees. With
``n_per_object = 1`` an object is its centre; with more, it is that many points spread
evenly along its outline, carried rigidly by the object's pose, so the mapping must move
and turn each object as a whole. Units are metres; the workspace is ``[0, 1] x [0, 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_teleop.mappings.poses import Poses

#: Workspace shown in plots and covered by property tests: ``((xmin, xmax), (ymin, ymax))``.
WORKSPACE = ((0.0, 1.0), (0.0, 1.0))


@dataclass(frozen=True)
class ToyObject:
    """One object: its outline in its own frame and its pose on each side."""

    name: str
    outline: np.ndarray  # (K, 2) polyline vertices in the object frame, metres
    closed: bool
    local_xy: tuple[float, float]
    local_yaw: float
    remote_xy: tuple[float, float]
    remote_yaw: float


def _regular(n: int, r: float, phase: float = 0.0) -> np.ndarray:
    a = phase + 2 * np.pi * np.arange(n) / n
    return r * np.stack([np.cos(a), np.sin(a)], axis=1)


def _star(r_out: float, r_in: float) -> np.ndarray:
    pts = []
    for k in range(10):
        r = r_out if k % 2 == 0 else r_in
        a = np.pi / 2 + k * np.pi / 5
        pts.append((r * np.cos(a), r * np.sin(a)))
    return np.array(pts)


def toy_objects() -> list[ToyObject]:
    """The five objects of the toy scene."""
    deg = np.pi / 180
    return [
        ToyObject("circle", _regular(48, 0.045), True, (0.22, 0.75), 0.0, (0.30, 0.82), 30 * deg),
        ToyObject(
            "triangle",
            _regular(3, 0.055, np.pi / 2),
            True,
            (0.75, 0.78),
            10 * deg,
            (0.66, 0.70),
            -35 * deg,
        ),
        ToyObject(
            "rectangle",
            np.array([[-0.06, -0.03], [0.06, -0.03], [0.06, 0.03], [-0.06, 0.03]]),
            True,
            (0.50, 0.45),
            0.0,
            (0.56, 0.52),
            55 * deg,
        ),
        ToyObject(
            "star", _star(0.055, 0.024), True, (0.22, 0.22), -10 * deg, (0.31, 0.15), 15 * deg
        ),
        ToyObject(
            "container",
            np.array([[-0.05, 0.04], [-0.05, -0.03], [0.05, -0.03], [0.05, 0.04]]),
            False,
            (0.78, 0.24),
            0.0,
            (0.74, 0.31),
            -60 * deg,
        ),
    ]


def sample_outline(obj: ToyObject, n: int) -> np.ndarray:
    """``n`` points evenly spaced by arc length along the outline (the centre if ``n == 1``)."""
    if n < 1:
        raise ValueError(f"need at least one point per object, got {n}")
    if n == 1:
        return np.zeros((1, 2))
    v = np.vstack([obj.outline, obj.outline[:1]]) if obj.closed else obj.outline
    seg = np.linalg.norm(np.diff(v, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    # A closed outline wraps, so its last sample must not repeat the first.
    t = np.linspace(0.0, s[-1], n, endpoint=not obj.closed)
    return np.stack([np.interp(t, s, v[:, 0]), np.interp(t, s, v[:, 1])], axis=1)


def _place(points: np.ndarray, xy, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return points @ np.array([[c, -s], [s, c]]).T + np.asarray(xy)


def toy_poses(n_per_object: int = 1) -> tuple[Poses, Poses, np.ndarray]:
    """Fit data of the toy scene.

    Returns:
        ``(local, remote, labels)``: corresponding ``Poses`` (5 * n_per_object each) and the
        index of the object each point belongs to.
    """
    lp, ly, rp, ry, lab = [], [], [], [], []
    for k, obj in enumerate(toy_objects()):
        pts = sample_outline(obj, n_per_object)
        lp.append(_place(pts, obj.local_xy, obj.local_yaw))
        rp.append(_place(pts, obj.remote_xy, obj.remote_yaw))
        ly.append(np.full(len(pts), obj.local_yaw))
        ry.append(np.full(len(pts), obj.remote_yaw))
        lab.append(np.full(len(pts), k))
    return (
        Poses.from_yaw(np.vstack(lp), np.concatenate(ly)),
        Poses.from_yaw(np.vstack(rp), np.concatenate(ry)),
        np.concatenate(lab),
    )


def placed_outline(obj: ToyObject, side: str) -> np.ndarray:
    """The object's outline vertices in world coordinates on ``side`` ("local"/"remote")."""
    if side == "local":
        return _place(obj.outline, obj.local_xy, obj.local_yaw)
    if side == "remote":
        return _place(obj.outline, obj.remote_xy, obj.remote_yaw)
    raise ValueError(f"side must be 'local' or 'remote', got {side!r}")
