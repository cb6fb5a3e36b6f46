"""Replaying a recorded pick-and-place episode: the trial rebuilt from the episode's
metadata (the task as it ran, its trial parameters and the fitted mapping beside the
dataset), its operator replaced by the recorded hand target and gripper command (a
:class:`~drake_teleop.recording.playback.PlaybackOperator`), and the outcome compared with
the recording: the end effectors' paths, the objects' poses and the placement errors.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from drake_teleop.mappings import load_mapping
from drake_teleop.recording.dataset import DatasetError, load_dataset, read_episode_metadata
from drake_teleop.recording.episode_data import (
    POSE_PARTS,
    columns,
    end_effector_errors,
    episode_frames,
    hand_trajectory,
    logged_at,
    quaternion_angles_deg,
    rms,
)
from drake_teleop.recording.features import ENVIRONMENT_STATE
from drake_teleop.recording.playback import playback_operator_factory
from drake_teleop.tasks.pick.record import RUNNER
from drake_teleop.tasks.pick.trial import object_pose_signal, simulate_task_trial
from drake_teleop.tasks.schema import load_task_text

__all__ = ["PickReplayReport", "is_pick_episode", "open_pick_metadata", "replay_pick_episode"]


@dataclasses.dataclass
class PickReplayReport:
    """How a replayed pick episode compares with its recording.

    Attributes:
        episode: the episode's index.
        task: the task's name.
        method: its mapping's kind.
        frames: the recorded frames compared.
        remote_path_rms_m: RMS over the frames of the remote end effector's position
            error, replayed vs recorded (m).
        remote_path_max_m: its largest value (m).
        local_path_rms_m: the same for the local end effector (m).
        object_position_error_m: per remote free object, the largest distance over the
            frames between its replayed and recorded position (m).
        object_angle_error_deg: per remote free object, the largest angle between its
            replayed and recorded orientation (degrees).
        placement_error_m, placement_error_deg: ``[recorded, replayed]`` largest
            ``at_frame`` distance and angle on the remote side at the end (``None``
            without an ``at_frame`` check).
        recorded_success, replayed_success: every remote predicate met.
        sim_time_s, wall_time_s: the replay's simulated and wall time.
    """

    episode: int
    task: str
    method: str
    frames: int
    remote_path_rms_m: float
    remote_path_max_m: float
    local_path_rms_m: float
    object_position_error_m: dict
    object_angle_error_deg: dict
    placement_error_m: list
    placement_error_deg: list
    recorded_success: bool
    replayed_success: bool
    sim_time_s: float
    wall_time_s: float


def is_pick_episode(metadata: dict) -> bool:
    """Whether an episode's metadata is a pick-and-place trial's."""
    return metadata.get("runner") == RUNNER


def replay_pick_episode(
    root: Path, k: int, metadata: dict, *, meshcat=None, progress=None
) -> PickReplayReport:
    """Re-simulates pick episode ``k`` of the dataset at ``root`` from its recorded
    actions.

    The trial is rebuilt as it was recorded (the task as the trial ran it, the operator's
    stiffness of its trial parameters, the fitted mapping), with the operator's hand
    target and gripper command played back from the recording instead of the scripted
    operator, until the recorded operator's end and the same settling time after it; the
    replayed logs are compared with the recorded frames.

    Raises:
        DatasetError: an episode without what a replay needs.
    """
    root = Path(root)
    m = metadata
    for key in ("task_yaml", "trial", "duration_s", "mapping_file", "method"):
        if m.get(key) is None:
            raise DatasetError(f"episode {k}: its metadata has no {key} (nothing to rebuild it)")
    base = None if m.get("base") is None else Path(m["base"])
    task = load_task_text(m["task_yaml"], f"episode {k}: task_yaml", base)
    mapping = load_mapping(root / m["mapping_file"])
    ds = load_dataset(root)
    frames = episode_frames(ds, k)
    trajectory = hand_trajectory(ds, frames)
    t_done = float(m["duration_s"])
    wall0 = time.perf_counter()
    metrics, logs = simulate_task_trial(
        task,
        m["method"],
        mapping,
        base=base,
        stiffness_scale=float(m["trial"].get("operator_stiffness_scale", 1.0)),
        progress=progress,
        meshcat=meshcat,
        operator_factory=playback_operator_factory(trajectory, t_done),
        t_done=t_done,
    )
    wall = time.perf_counter() - wall0
    return _compare(ds, m, k, frames, logs, metrics, wall)


def _compare(ds, m, k, frames, logs, metrics, wall) -> PickReplayReport:
    keep, errors = end_effector_errors(ds, frames, logs)
    t = frames["t"][keep]
    position, angle = {}, {}
    for name in m.get("objects", {}).get("remote", []):
        signal = object_pose_signal("remote", name)
        recorded = frames[ENVIRONMENT_STATE][keep][
            :, columns(ds, ENVIRONMENT_STATE, signal, POSE_PARTS)
        ]
        replayed = logged_at(logs, signal, t)
        position[name] = float(np.linalg.norm(replayed[:, :3] - recorded[:, :3], axis=1).max())
        angle[name] = float(quaternion_angles_deg(replayed[:, 3:], recorded[:, 3:]).max())
    return PickReplayReport(
        episode=k,
        task=str(m.get("task")),
        method=m["method"],
        frames=int(keep.sum()),
        remote_path_rms_m=rms(errors["remote"]),
        remote_path_max_m=float(errors["remote"].max()),
        local_path_rms_m=rms(errors["local"]),
        object_position_error_m=position,
        object_angle_error_deg=angle,
        placement_error_m=[m.get("placement_error_m"), metrics["placement_error_m"]],
        placement_error_deg=[m.get("placement_error_deg"), metrics["placement_error_deg"]],
        recorded_success=bool(m.get("success")),
        replayed_success=bool(metrics["success"]),
        sim_time_s=float(metrics["sim_time_s"]),
        wall_time_s=wall,
    )


def open_pick_metadata(root: Path, k: int) -> dict | None:
    """Episode ``k``'s metadata if it is a pick trial's (``None``: another runner's or
    none; the caller's replay says which)."""
    meta = {e["episode_index"]: e for e in read_episode_metadata(root)}
    m = meta.get(k)
    return m if m is not None and is_pick_episode(m) else None
