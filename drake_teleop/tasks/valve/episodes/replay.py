"""Replaying a recorded valve episode: the trial rebuilt from the episode's metadata
(config, scene, robots, trial parameters and the fitted mapping beside the dataset), its
operator replaced by the recorded actions (a
:class:`~drake_teleop.recording.playback.PlaybackOperator`), and the outcome compared with
the recording.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from drake_teleop.common.config_io import load_typed_text
from drake_teleop.mappings import load_mapping
from drake_teleop.recording.dataset import DatasetError, load_dataset, read_episode_metadata
from drake_teleop.recording.episode_data import (
    columns,
    end_effector_errors,
    episode_frames,
    logged_at,
    recorded_hand,
    rms,
)
from drake_teleop.recording.features import ENVIRONMENT_STATE
from drake_teleop.recording.playback import HandTargetTrajectory, playback_operator_factory
from drake_teleop.recording.recording_config import RecordConfig
from drake_teleop.robots.robot_config import RobotConfig
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.experiment_config import OutputConfig, load_config
from drake_teleop.tasks.valve.scene.config import ValveSceneConfig
from drake_teleop.tasks.valve.trial import run_trial

__all__ = ["RecordedEpisode", "ReplayReport", "open_episode", "replay_episode"]


@dataclasses.dataclass
class ReplayReport:
    """How a replayed episode compares with its recording.

    Attributes:
        episode: the episode's index.
        method: its mapping's kind.
        frames: the recorded frames compared.
        remote_path_rms_m: RMS over the frames of the remote end effector's position
            error, replayed vs recorded (m).
        remote_path_max_m: its largest value (m).
        local_path_rms_m: the same for the local end effector (m).
        valve_angle_error_deg: per task valve, the largest difference over the frames
            between the replayed and the recorded angle (degrees).
        final_valve_angles_deg: per task valve, ``[recorded, replayed]`` at the last frame.
        recorded_success, replayed_success: every task valve turned (>= 85 degrees).
        sim_time_s, wall_time_s: the replay's simulated and wall time.
    """

    episode: int
    method: str
    frames: int
    remote_path_rms_m: float
    remote_path_max_m: float
    local_path_rms_m: float
    valve_angle_error_deg: dict
    final_valve_angles_deg: dict
    recorded_success: bool
    replayed_success: bool
    sim_time_s: float
    wall_time_s: float


@dataclasses.dataclass
class RecordedEpisode:
    """One recorded valve episode, opened and checked: what a replay or a transport
    rebuilds its trial from.

    Attributes:
        ds: the loaded ``LeRobotDataset``.
        k: the episode's index.
        metadata: its drake-teleop metadata.
        config: the experiment config it ran with.
        scene: its nominal scene (before the trial's perturbation).
        robots: its robots by side.
        trial: its trial parameters.
        frames: its vectors (:func:`episode_frames`).
        hand_target: the recorded operator hand targets, ``(N, 7)`` poses.
        gripper_command: the recorded gripper commands, ``(N,)``.
    """

    ds: object
    k: int
    metadata: dict
    config: object
    scene: ValveSceneConfig
    robots: dict
    trial: valve_trials.TrialParams
    frames: dict
    hand_target: np.ndarray
    gripper_command: np.ndarray


def open_episode(root: Path, k: int = 0, *, error=DatasetError, check=None) -> RecordedEpisode:
    """Episode ``k`` of the dataset at ``root`` with what rebuilding its trial needs.

    Args:
        root: the dataset's folder.
        k: the episode's index.
        error: the :class:`~drake_teleop.common.errors.InputError` class raised.
        check: called as ``check(metadata, k)`` before anything is parsed (raises).

    Raises:
        error: no such episode, or an episode without what a rebuild needs.
        DatasetError: not a dataset LeRobot loads.
    """
    root = Path(root)
    ds = load_dataset(root)
    meta = {m["episode_index"]: m for m in read_episode_metadata(root)}
    n = int(ds.meta.total_episodes)
    if not 0 <= k < n:
        raise error(f"--episode {k}: {root} has {n} episode(s), numbered from 0")
    if k not in meta:
        raise error(f"--episode {k}: {root} has no drake-teleop metadata for it")
    m = meta[k]
    if check is not None:
        check(m, k)
    for key in ("experiment_yaml", "scene_yaml", "robots_yaml", "trial", "metrics"):
        if key not in m:
            raise error(f"episode {k}: its metadata has no {key} (nothing to rebuild it)")
    config = load_config(m["experiment_yaml"], f"episode {k}: experiment_yaml")
    scene = load_typed_text(
        ValveSceneConfig, m["scene_yaml"], f"episode {k}: scene_yaml", what="valve scene"
    )
    robots = {
        side: load_typed_text(RobotConfig, text, f"episode {k}: robots_yaml.{side}", what="robot")
        for side, text in m["robots_yaml"].items()
    }
    frames = episode_frames(ds, k)
    hand_target, gripper_command = recorded_hand(ds, frames, error)
    return RecordedEpisode(
        ds=ds,
        k=k,
        metadata=m,
        config=config,
        scene=scene,
        robots=robots,
        trial=valve_trials.TrialParams(**m["trial"]),
        frames=frames,
        hand_target=hand_target,
        gripper_command=gripper_command,
    )


def replay_episode(root: Path, k: int = 0, *, meshcat=None, progress=None) -> ReplayReport:
    """Re-simulates episode ``k`` of the dataset at ``root`` from its recorded actions.

    The trial is rebuilt as it was recorded (the experiment config, nominal scene and
    robots of the episode's metadata, its trial parameters, its fitted mapping), with the
    operator's hand target and gripper command played back from the recording instead of
    the scripted operator; the result is compared with the recorded states.

    Raises:
        DatasetError: no such episode, or an episode without what a replay needs.
    """
    root = Path(root)
    ep = open_episode(root, k)
    m = ep.metadata
    if "mapping_file" not in m:
        raise DatasetError(f"episode {k}: its metadata has no mapping_file (nothing to rebuild it)")
    mapping = load_mapping(root / m["mapping_file"])
    config = ep.config
    # The recorded hand plays the operator's part: no plan to follow, nothing written.
    config.operator.kind = "ideal"
    config.output = OutputConfig(use_cache=False, plots=False)
    config.record = RecordConfig()
    config.run.parallel_sides = False

    frames = ep.frames
    trajectory = HandTargetTrajectory(frames["t"], ep.hand_target, ep.gripper_command)
    t_done = float(m["metrics"]["sim_time_s"])

    operator_factory = playback_operator_factory(trajectory, t_done)
    metrics, _, logs = run_trial(
        ep.scene,
        m["method"],
        ep.trial,
        config,
        robots=ep.robots,
        mapping=mapping,
        fit_info=m["mapping"].get("fit") or {},
        meshcat=meshcat,
        t_max=t_done,
        progress=progress,
        operator_factory=operator_factory,
    )
    return _compare(ep.ds, m, k, frames, logs, metrics)


def _compare(ds, m: dict, k: int, frames: dict, logs: dict, metrics: dict) -> ReplayReport:
    keep, errors = end_effector_errors(ds, frames, logs)
    t = frames["t"][keep]
    valves = metrics["task_valves"]
    angle_error, final = {}, {}
    for i in valves:
        col = columns(ds, ENVIRONMENT_STATE, f"remote_valve{i}", ("angle",))[0]
        recorded = np.rad2deg(frames[ENVIRONMENT_STATE][keep][:, col])
        replayed = np.rad2deg(logged_at(logs, f"remote_valve{i}_state", t)[:, 0])
        angle_error[f"valve{i}"] = float(np.abs(replayed - recorded).max())
        final[f"valve{i}"] = [float(recorded[-1]), float(replayed[-1])]
    return ReplayReport(
        episode=k,
        method=m["method"],
        frames=int(keep.sum()),
        remote_path_rms_m=rms(errors["remote"]),
        remote_path_max_m=float(errors["remote"].max()),
        local_path_rms_m=rms(errors["local"]),
        valve_angle_error_deg=angle_error,
        final_valve_angles_deg=final,
        recorded_success=bool(m.get("success")),
        replayed_success=bool(metrics.get("all_remote_turned")),
        sim_time_s=float(metrics["sim_time_s"]),
        wall_time_s=float(metrics["wall_time_s"]),
    )
