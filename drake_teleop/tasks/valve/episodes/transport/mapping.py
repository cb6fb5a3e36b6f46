"""A transport through a mapping: fitted from the source layout's grasps to a new
layout's with the valve runner's fit, and evaluated on the recorded hand target as it is
played back (:class:`MappedHandTargetTrajectory`)."""

from __future__ import annotations

import numpy as np

from drake_teleop.mappings import FlowMapping, IterativeMapping
from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.poses import Poses
from drake_teleop.recording.playback import HandTargetTrajectory
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve.episodes.transport.source import METHODS
from drake_teleop.tasks.valve.experiment_config import (
    IterativeFitConfig,
    NNFitConfig,
    fit_overrides,
)

__all__ = ["MappedHandTargetTrajectory", "fit_transport", "map_samples"]


def fit_transport(method: str, source: Poses, target: Poses, config=None):
    """The mapping from the source layout's fit data to the new layout's: the valve
    runner's fit (its settings, and the config's ``fit`` overrides); the NN is not
    cached (its cache is keyed by scenes)."""
    if method == "iterative":
        over = {} if config is None else fit_overrides(config.fit.iterative, IterativeFitConfig())
        return IterativeMapping.fit(source, target, **{**valve_fits.ITERATIVE_SETTINGS, **over})
    if method == "nn":
        over = {} if config is None else fit_overrides(config.fit.nn, NNFitConfig())
        return FlowMapping.fit(source, target, progress=False,
                               **{**valve_fits.NN_SETTINGS, **over})  # fmt: skip
    raise ValueError(f"unknown transport method {method!r}; choose from {METHODS}")


class MappedHandTargetTrajectory:
    """A recorded hand target mapped to another layout as it is played back.

    At each time the recorded target (:class:`HandTargetTrajectory`: pose, twist,
    gripper command) is mapped: ``p -> phi_x(p)``, ``q -> g(p) q``, ``v -> J v``,
    ``w -> R(g) w + W v``; the gripper command and the timing are the recording's.

    Args:
        recorded: the recorded :class:`HandTargetTrajectory`.
        mapping: the transport's mapping (source layout -> new layout, local world).
    """

    def __init__(self, recorded: HandTargetTrajectory, mapping):
        self._recorded = recorded
        self._mapping = mapping
        self._buf = np.zeros(14)
        self.t = recorded.t

    @property
    def t_end(self) -> float:
        return self._recorded.t_end

    def target(self, time: float, out: np.ndarray) -> None:
        """Writes ``[p (3), q (4), w (3), v (3), width (1)]`` at ``time`` into ``out``."""
        b = self._buf
        self._recorded.target(time, b)
        p2, q2, v2, w2 = self._mapping.forward_with_velocity(b[:3], b[3:7], b[10:13], b[7:10])
        out[:3] = p2
        out[3:7] = q2
        out[7:10] = w2
        out[10:13] = v2
        out[13] = b[13]


def map_samples(mapping, poses: np.ndarray) -> np.ndarray:
    """The ``(N, 7)`` poses ``[p, q_wxyz]`` mapped through ``mapping`` (positions through
    ``phi_x``, orientations through ``g``)."""
    p2, q2 = mapping.forward(poses[:, :3], quat.normalize(poses[:, 3:7]))
    return np.hstack([p2, q2])
