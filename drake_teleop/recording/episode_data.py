"""A recorded episode's numbers, read back: its frames, named columns, the recorded
operator actions, and how a re-simulation's logs compare with them (what every task's
replay and transport starts from)."""

from __future__ import annotations

import numpy as np

from drake_teleop.recording.dataset import DatasetError
from drake_teleop.recording.features import ACTION, ENVIRONMENT_STATE, STATE
from drake_teleop.recording.playback import HandTargetTrajectory

__all__ = [
    "POSE_PARTS",
    "columns",
    "end_effector_errors",
    "episode_frames",
    "hand_trajectory",
    "logged_at",
    "quaternion_angles_deg",
    "recorded_hand",
    "rms",
]

#: The element names of a recorded pose, after its signal's name.
POSE_PARTS = ("x", "y", "z", "qw", "qx", "qy", "qz")


def episode_frames(ds, k: int) -> dict:
    """Episode ``k``'s vectors as float64 arrays by element name group:
    ``{"t": (N,), STATE: (N, n), ACTION: ..., ENVIRONMENT_STATE: ...}`` (no video decoded)."""
    ep = ds.meta.episodes[k]
    rows = ds.hf_dataset.select(range(ep["dataset_from_index"], ep["dataset_to_index"]))
    rows = rows.with_format("numpy")
    out = {"t": np.asarray(rows["timestamp"], float)}
    for key in (STATE, ACTION, ENVIRONMENT_STATE):
        if key in ds.features:
            out[key] = np.stack(rows[key]).astype(float)
    return out


def columns(ds, key: str, prefix: str, parts, error=DatasetError) -> list[int]:
    """The indices in the dataset's ``key`` vector of the elements ``prefix.part`` (or
    ``prefix`` itself for a part ``None``).

    Raises:
        error: the dataset has no such element (not recorded by drake-teleop).
    """
    names = list(ds.features[key]["names"]) if key in ds.features else []
    try:
        return [names.index(f"{prefix}.{p}" if p else prefix) for p in parts]
    except ValueError:
        raise error(f"the dataset's {key} has no {prefix}: not recorded by drake-teleop") from None


def recorded_hand(ds, frames: dict, error=DatasetError) -> tuple[np.ndarray, np.ndarray]:
    """The recorded operator actions of ``frames``: hand targets ``(N, 7)`` and gripper
    commands ``(N,)``."""
    target = frames[ACTION][:, columns(ds, ACTION, "operator_hand_target", POSE_PARTS, error)]
    width = frames[ACTION][:, columns(ds, ACTION, "gripper_command", [None], error)[0]]
    return target, width


def hand_trajectory(ds, frames: dict) -> HandTargetTrajectory:
    """The recorded hand target of ``frames`` as a function of time (for a playback)."""
    return HandTargetTrajectory(frames["t"], *recorded_hand(ds, frames))


def logged_at(logs: dict, name: str, t: np.ndarray) -> np.ndarray:
    """The logged signal ``name`` at the times ``t``, linear between its samples."""
    tl, x = logs[f"{name}_t"], logs[name]
    return np.column_stack([np.interp(t, tl, x[:, j]) for j in range(x.shape[1])])


def quaternion_angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The angles between the rotations of the unit quaternion rows of ``a`` and ``b``."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    dot = np.clip(np.abs(np.sum(a * b, axis=1)), 0.0, 1.0)
    return np.rad2deg(2.0 * np.arccos(dot))


def end_effector_errors(ds, frames: dict, logs: dict) -> tuple[np.ndarray, dict]:
    """How far the replayed end effectors were from the recorded ones at the frames.

    Frames past the replay's end (a replay that stopped early) are not compared.

    Returns:
        ``(keep, errors)``: the compared frames (a mask over ``frames``) and per side
        (``local``, ``remote``) the position error at each of them (m).
    """
    t = frames["t"]
    t_end = min(float(logs["remote_ee_pose_t"][-1]), float(t[-1]))
    keep = t <= t_end + 1e-9
    errors = {}
    for side in ("remote", "local"):
        cols = columns(ds, STATE, f"{side}_ee_pose", ("x", "y", "z"))
        replayed = logged_at(logs, f"{side}_ee_pose", t[keep])[:, :3]
        errors[side] = np.linalg.norm(replayed - frames[STATE][keep][:, cols], axis=1)
    return keep, errors


def rms(x: np.ndarray) -> float:
    """The root mean square of ``x``."""
    return float(np.sqrt(np.mean(np.square(x))))
