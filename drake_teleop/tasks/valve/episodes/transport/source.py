"""A recorded valve episode as a transport's source: the one error class of a transport,
the methods it knows, and :func:`load_source` (the episode, checked to be a valve
episode, with its recorded hand target)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from drake_teleop.common.config_io import load_typed_text
from drake_teleop.common.errors import InputError
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.episodes.replay import open_episode
from drake_teleop.tasks.valve.scene.config import ValveSceneConfig

__all__ = [
    "BASELINES",
    "METHODS",
    "SourceEpisode",
    "TransportError",
    "check_valve_episode",
    "load_source",
]

#: The mapping methods a path can be transported with, and the baseline.
METHODS = ("iterative", "nn")
BASELINES = ("rigid",)


class TransportError(InputError):
    """A dataset, episode or option that cannot be transported (one line)."""


@dataclasses.dataclass
class SourceEpisode:
    """A recorded valve episode, as much of it as a transport needs.

    Attributes:
        root: the dataset folder; ``episode``: the episode's index.
        metadata: its line of the dataset's episode metadata.
        config: the experiment's config it was recorded with.
        scene: the trial's (perturbed) scene: the source layout.
        nominal: the nominal scene it was perturbed from (what the scene checks judge,
            as ``run_trial`` judges it: a perturbation may bring two valves a millimetre
            closer than the checks allow).
        robots: ``{"local": RobotConfig, "remote": RobotConfig}``.
        trial: the trial's parameters (its valve perturbation, relative to the block,
            is the same in every layout).
        method: the recorded mapping's kind.
        t, poses, widths: the recorded hand target (``(N,)``, ``(N, 7)``, ``(N,)``).
        t_done: when the recorded operator was done (s).
        fps: the recording's rate.
    """

    root: Path
    episode: int
    metadata: dict
    config: object
    scene: ValveSceneConfig
    nominal: ValveSceneConfig
    robots: dict
    trial: valve_trials.TrialParams
    method: str
    t: np.ndarray
    poses: np.ndarray
    widths: np.ndarray
    t_done: float
    fps: int


def check_valve_episode(m: dict, k: int) -> None:
    """Raises :class:`TransportError` unless the metadata ``m`` of episode ``k`` is a
    replayable valve episode (recorded by ``drake-teleop valve``)."""
    if m.get("source") == "interactive":
        raise TransportError(
            f"episode {k} is an interactive session: no experiment config to rebuild its "
            "trial from; transport episodes recorded by drake-teleop valve"
        )
    for key in ("experiment_yaml", "scene_yaml", "robots_yaml", "trial", "metrics"):
        if key not in m:
            raise TransportError(
                f"episode {k}: its metadata has no {key}: not a valve episode recorded by "
                "drake-teleop valve (transport supports the valve task only)"
            )
    try:
        load_typed_text(ValveSceneConfig, m["scene_yaml"], f"episode {k}: scene_yaml",
                        what="valve scene")  # fmt: skip
    except InputError as e:
        raise TransportError(
            f"episode {k}: its scene is not a valve scene ({e}); transport supports the "
            "valve task only"
        ) from None


def load_source(root: Path, k: int = 0) -> SourceEpisode:
    """Episode ``k`` of the dataset at ``root``, checked to be a valve episode.

    Raises:
        TransportError: no such episode, or not a valve episode.
        DatasetError: not a dataset LeRobot loads.
    """
    root = Path(root)
    ep = open_episode(root, k, error=TransportError, check=check_valve_episode)
    m = ep.metadata
    return SourceEpisode(
        root=root,
        episode=k,
        metadata=m,
        config=ep.config,
        scene=valve_trials.perturb_scene(ep.scene, ep.trial),
        nominal=ep.scene,
        robots=ep.robots,
        trial=ep.trial,
        method=m["method"],
        t=ep.frames["t"],
        poses=ep.hand_target,
        widths=ep.gripper_command,
        t_done=float(m["metrics"]["sim_time_s"]),
        fps=int(ep.ds.fps),
    )
