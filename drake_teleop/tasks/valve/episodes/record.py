"""A valve run recorded as a LeRobot dataset: each trial's recording extension and its
episode's metadata (:mod:`drake_teleop.recording` does the recording itself).

:func:`trial_extension` makes the trial's recording extension
(joint names for the state, each scene camera aimed at its side's valves, the wrist camera
on the remote end effector); :func:`episode_metadata` is what the episode's line of the
dataset's ``meta/drake_teleop_episodes.jsonl`` says about the trial.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from drake_teleop.recording import session
from drake_teleop.recording.features import teleop_features
from drake_teleop.recording.session import MakeRecording, Recording
from drake_teleop.tasks.valve.experiment_config import ValveExperimentConfig, dump_config
from drake_teleop.tasks.valve.scene.geometry import grasp_transforms

__all__ = [
    "check_recording",
    "episode_metadata",
    "expected_features",
    "make_recording",
    "task_text",
    "trial_extension",
]


def expected_features(config: ValveExperimentConfig, scene, robots: dict) -> dict:
    """The features a recording of this run has
    (:func:`~drake_teleop.recording.features.teleop_features`): these robots' signals,
    the remote valves of ``scene`` and the cameras of ``config.record``."""
    # Named as trial_setup.make_config names them.
    sizes = {f"remote_valve{i}_state": 2 for i in range(len(scene.remote.valves))}
    rec = config.record
    return teleop_features(
        robots, sizes, cameras=rec.camera_names, image_shape=(rec.height, rec.width, 3)
    )


def check_recording(config: ValveExperimentConfig, scene, robots: dict, out=None) -> None:
    """:func:`~drake_teleop.recording.session.check_recording` of this run's recording
    into the run folder ``out``: one line, before any work."""
    if config.record.active:
        session.check_recording(config.record, expected_features(config, scene, robots), out)


def make_recording(config: ValveExperimentConfig, out, robots: dict, scene) -> Recording | None:
    """The run's recording (``None`` without ``record.enabled`` or ``record.to``),
    checked (:func:`check_recording`)."""
    if not config.record.active:
        return None
    check_recording(config, scene, robots, out)
    robot_type = f"{robots['local'].name}/{robots['remote'].name}"
    return MakeRecording(
        config.record,
        out,
        robot_type=robot_type,
        features=expected_features(config, scene, robots),
    )


def task_text(method: str, n_valves: int) -> str:
    """The episode's task (LeRobot's language instruction)."""
    return f"turn {n_valves} valve(s) by a quarter turn each ({method} mapping)"


def trial_extension(
    recording: Recording, method: str, sc, robots: dict, n_valves: int, external=None
):
    """The trial's recording extension (for ``run_trial``'s ``extensions``), on the
    perturbed scene ``sc``; ``external``: the extension's signals from outside the
    bilateral diagram (the interactive session's operator)."""
    look_at = {
        side: np.mean([X.translation() for X in grasp_transforms(sc, side)], axis=0)
        for side in ("local", "remote")
    }
    return recording.extension(
        task_text(method, n_valves),
        joint_names={side: list(r.arm_joints) for side, r in robots.items()},
        look_at=look_at,
        wrist_frame=robots["remote"].end_effector_frame,
        external=external,
    )


def episode_metadata(
    config: ValveExperimentConfig,
    method: str,
    k: int,
    trial,
    robots: dict,
    metrics: dict,
    scene=None,
) -> dict:
    """The episode's metadata: method, mapping (kind and fit settings), robots, seeds,
    success (every remote valve turned), the trial's metrics and the link's settings;
    and, for ``drake-teleop replay``, the experiment's config, the nominal ``scene`` and
    the robots as YAML (what rebuilds the trial)."""
    fit = {"iterative": config.fit.iterative, "nn": config.fit.nn}.get(method)
    rebuild = {
        "experiment_yaml": dump_config(config),
        "robots_yaml": {side: yaml_dump_typed(r) for side, r in robots.items()},
    }
    if scene is not None:
        rebuild["scene_yaml"] = yaml_dump_typed(scene)
    return {
        "method": method,
        "mapping": {
            "kind": method,
            "fit_settings": None if fit is None else dataclasses.asdict(fit),
            "fit": metrics.get("fit"),
        },
        "robots": {side: r.name for side, r in robots.items()},
        "scene": config.scene.name,
        "seed": config.seed,
        "trial_index": k,
        "trial": dataclasses.asdict(trial),
        "success": bool(metrics.get("all_remote_turned", False)),
        "done": bool(metrics.get("done", False)),
        "channel": dataclasses.asdict(config.link.channel),
        "feedback": dataclasses.asdict(config.link.feedback),
        "operator": config.operator.kind,
        "record": dataclasses.asdict(config.record),
        "metrics": metrics,
        **rebuild,
    }
