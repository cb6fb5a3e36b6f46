"""The rigid baseline of a transport (MimicGen's per-segment transforms): a hand path cut
at the grasp and release events of its gripper command, each segment moved rigidly with
the valve it acts on, and interpolations inserted at the seams (:func:`rigid_path`)."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_teleop.mappings import quaternion as quat
from drake_teleop.tasks.valve.episodes.transport.source import TransportError

__all__ = ["gripper_events", "rigid_path"]


def gripper_events(widths: np.ndarray) -> list[tuple[int, str]]:
    """The grasp and release events of a gripper command: ``(index, "grasp" | "release")``
    at the first sample past the midpoint between its widest and narrowest command."""
    w = np.asarray(widths, float)
    if len(w) < 2 or np.ptp(w) < 1e-6:
        return []
    closed = w < 0.5 * (w.max() + w.min())
    out = []
    for i in range(1, len(w)):
        if closed[i] and not closed[i - 1]:
            out.append((i, "grasp"))
        elif closed[i - 1] and not closed[i]:
            out.append((i, "release"))
    return out


def _transform(pose) -> RigidTransform:
    return RigidTransform(RotationMatrix(quat.to_matrix(quat.normalize(pose[3:7]))), pose[:3])


def _pose(X: RigidTransform) -> np.ndarray:
    return np.concatenate([X.translation(), X.rotation().ToQuaternion().wxyz()])


def _slerp(q0, q1, s: float) -> np.ndarray:
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    d = min(1.0, float(np.dot(q0, q1)))
    theta = np.arccos(d)
    if theta < 1e-9:
        return q0
    return (np.sin((1 - s) * theta) * q0 + np.sin(s * theta) * q1) / np.sin(theta)


def rigid_path(
    t: np.ndarray,
    poses: np.ndarray,
    widths: np.ndarray,
    source_targets: list,
    new_targets: list,
    *,
    interp_s: float = 0.25,
    fps: float | None = None,
) -> dict:
    """MimicGen's per-segment rigid transport of a hand path.

    The path is cut at the grasp and release events (:func:`gripper_events`). The valve
    a segment acts on is the one whose source grasp is nearest the hand at the segment's
    grasp: a segment ending at a grasp and the one starting there are that grasp's, a
    segment after a release belongs to the next grasp (the last one to the last grasp).
    Each segment is moved by ``X_new X_source^-1`` of its valve's grasps. Between two
    segments a linear interpolation (positions linear, orientations slerp) of
    ``round(interp_s * fps)`` samples is inserted, from the last moved pose of the one to
    the first of the next, the gripper command held; what follows is shifted by its
    length (the path gets longer, as MimicGen's generated demonstrations do).

    Args:
        t, poses, widths: the recorded hand target (``(N,)``, ``(N, 7)``, ``(N,)``).
        source_targets, new_targets: per valve, the grasp ``RigidTransform`` in the
            source and the new layout (local world).
        interp_s: the interpolation's length (s), >= 0.
        fps: the samples' rate (default: from ``t``).

    Returns:
        ``{"t", "poses", "widths"}`` of the moved path, ``"segments"``: per segment
        ``[first index, end index, valve]`` (source samples), ``"inserted_s"``: the
        time added.

    Raises:
        TransportError: the gripper command has no grasp event.
    """
    t = np.asarray(t, float)
    poses = np.asarray(poses, float)
    widths = np.asarray(widths, float)
    events = gripper_events(widths)
    grasps = [i for i, kind in events if kind == "grasp"]
    if not grasps:
        raise TransportError(
            "the episode's gripper command never closes: no grasp event to cut the rigid "
            "baseline's segments at"
        )
    src_p = np.array([X.translation() for X in source_targets])
    grasp_valve = {i: int(np.argmin(np.linalg.norm(src_p - poses[i, :3], axis=1))) for i in grasps}
    cuts = [0] + [i for i, _ in events] + [len(t)]
    segments = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b <= a:
            continue
        # The segment's grasp: the one it starts at, else the next one, else the last.
        if a in grasp_valve:
            g = a
        else:
            later = [i for i in grasps if i >= b]
            g = later[0] if later else grasps[-1]
        segments.append([a, b, grasp_valve[g]])
    if fps is None:
        fps = 1.0 / float(np.median(np.diff(t)))
    n_interp = int(round(max(0.0, interp_s) * fps))
    dt = 1.0 / fps
    out_t, out_p, out_w = [], [], []
    shift = 0.0
    prev = None
    for a, b, v in segments:
        T = new_targets[v].multiply(source_targets[v].inverse())
        moved = np.array([_pose(T.multiply(_transform(poses[i]))) for i in range(a, b)])
        if prev is not None and n_interp > 0:
            last_p, last_t, last_w = prev
            for j in range(1, n_interp + 1):
                s = j / (n_interp + 1)
                p = (1 - s) * last_p[:3] + s * moved[0, :3]
                q = _slerp(last_p[3:7], moved[0, 3:7], s)
                out_p.append(np.concatenate([p, q]))
                out_t.append(last_t + j * dt)
                out_w.append(last_w)
            shift += n_interp * dt
        for k, i in enumerate(range(a, b)):
            out_p.append(moved[k])
            out_t.append(t[i] + shift)
            out_w.append(widths[i])
        prev = (moved[-1], t[b - 1] + shift, widths[b - 1])
    return {
        "t": np.array(out_t),
        "poses": np.array(out_p),
        "widths": np.array(out_w),
        "segments": segments,
        "inserted_s": shift,
    }
