"""A pick-and-place run recorded as a LeRobot dataset: each trial's recording extension and
its episode's metadata (:mod:`drake_teleop.recording` does the recording itself).

A pick task's environment state is its free objects' poses on both sides, as they are in
the plants (no pose estimator runs: these are the true poses; the direct baseline's local
world has no objects, so its local columns hold where the task places them).
:func:`check_recording` refuses a recording that cannot be made before any work;
:func:`trial_extension` makes the trial's extension (each scene camera aimed at its side's
objects); :func:`episode_metadata` is the episode's line of the dataset's
``meta/drake_teleop_episodes.jsonl``, with what ``drake-teleop replay`` rebuilds it from.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from drake_teleop.recording import session
from drake_teleop.recording.features import teleop_features
from drake_teleop.recording.recording_config import RecordConfig
from drake_teleop.recording.session import MakeRecording, Recording
from drake_teleop.tasks.pick.trial import free_objects, object_pose_signal
from drake_teleop.tasks.schema.config import EVENT_SIDES, TaskConfig
from drake_teleop.tasks.schema.geometry import object_transforms
from drake_teleop.tasks.valve.fits import ITERATIVE_SETTINGS, NN_SETTINGS
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.world.world_config import SideConfig

__all__ = [
    "RUNNER",
    "check_recording",
    "episode_metadata",
    "expected_features",
    "make_recording",
    "task_text",
    "trial_extension",
    "trial_robots",
]

#: The ``runner`` of a pick episode's metadata (what ``drake-teleop replay`` dispatches on).
RUNNER = "pick-and-place"


def trial_robots() -> dict:
    """``{side: RobotConfig}`` of a pick trial (the shipped Panda on both sides)."""
    return {side: SideConfig().robot for side in EVENT_SIDES}


def expected_features(task: TaskConfig, record: RecordConfig) -> dict:
    """The features a recording of ``task``'s trials has
    (:func:`~drake_teleop.recording.features.teleop_features`): the Pandas' signals, each
    side's free objects' poses and the cameras of ``record``."""
    sizes = {
        object_pose_signal(side, name): 7
        for side in EVENT_SIDES
        for name in free_objects(task, side)
    }
    return teleop_features(
        trial_robots(),
        sizes,
        cameras=record.camera_names,
        image_shape=(record.height, record.width, 3),
    )


def check_recording(record: RecordConfig, task: TaskConfig, out=None) -> None:
    """:func:`~drake_teleop.recording.session.check_recording` of a recording of
    ``task``'s trials into the run folder ``out``: one line, before any work."""
    if record.active:
        session.check_recording(record, expected_features(task, record), out)


def make_recording(record: RecordConfig, task: TaskConfig, out) -> Recording | None:
    """The run's recording (``None`` unless ``record.active``), checked
    (:func:`check_recording`)."""
    if not record.active:
        return None
    check_recording(record, task, out)
    robots = trial_robots()
    return MakeRecording(
        record,
        out,
        robot_type=f"{robots['local'].name}/{robots['remote'].name}",
        features=expected_features(task, record),
    )


def task_text(task: TaskConfig, method: str) -> str:
    """The episode's task (LeRobot's language instruction)."""
    steps = ", ".join(dict.fromkeys(s.object for s in task.plan if getattr(s, "object", "")))
    what = f": {steps}" if steps else ""
    return f"{task.name}{what} ({method} mapping)"


def trial_extension(recording: Recording, task: TaskConfig, method: str):
    """The trial's recording extension (for ``run_task_trial``'s ``extensions``), on the
    trial's (perturbed) ``task``: each scene camera looks at the middle of its side's
    objects."""
    robots = trial_robots()
    look_at = {}
    for side in EVENT_SIDES:
        X = object_transforms(task, side)
        if X:
            look_at[side] = np.mean([x.translation() for x in X.values()], axis=0)
    return recording.extension(
        task_text(task, method),
        joint_names={side: list(r.arm_joints) for side, r in robots.items()},
        look_at=look_at,
        wrist_frame=robots["remote"].end_effector_frame,
    )


def episode_metadata(
    task: TaskConfig,
    method: str,
    k: int,
    trial,
    metrics: dict,
    *,
    record: RecordConfig,
    task_file: str | None = None,
    base: Path | None = None,
    seed: int | None = None,
) -> dict:
    """The episode's metadata: the task (its name, file and YAML as the trial ran it, its
    poses perturbed), method, mapping (kind and fit settings; the fitted mapping is saved
    beside the dataset), robots, seed and trial parameters, success and placement
    metrics, the link's settings, and what ``drake-teleop replay`` rebuilds the trial
    from (``task_yaml``, ``base``, ``trial``, ``metrics.duration_s``)."""
    fit = {"iterative": ITERATIVE_SETTINGS, "nn": NN_SETTINGS}.get(method)
    link = BilateralTeleopConfig()  # a pick trial's link: the defaults (an ideal channel)
    robots = trial_robots()
    return {
        "runner": RUNNER,
        "task": task.name,
        "task_file": task_file,
        "task_yaml": yaml_dump_typed(task),
        "base": None if base is None else str(base),
        "method": method,
        "mapping": {"kind": method, "fit_settings": None if fit is None else dict(fit)},
        "robots": {side: r.name for side, r in robots.items()},
        "objects": {side: free_objects(task, side) for side in EVENT_SIDES},
        "seed": seed,
        "trial_index": k,
        "trial": dataclasses.asdict(trial),
        "success": bool(metrics.get("success", False)),
        "placement_error_m": metrics.get("placement_error_m"),
        "placement_error_deg": metrics.get("placement_error_deg"),
        "duration_s": metrics.get("duration_s"),
        "operator": "ideal",
        "channel": dataclasses.asdict(link.channel),
        "feedback": dataclasses.asdict(link.feedback),
        "record": dataclasses.asdict(record),
        "metrics": metrics,
    }
