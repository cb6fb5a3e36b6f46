"""Trials of the valve experiment: what changes between the runs of a study."""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
import copy
from dataclasses import dataclass

import numpy as np

from drake_teleop.tasks.valve.scene.config import ValveSceneConfig
from drake_teleop.tasks.valve.scene.geometry import _side


@dataclass
class TrialParams:
    """What one trial varies, as a real study's repetitions would.

    Attributes:
        seed: the seed the trial was drawn from.
        position_noise_m: std of the per-valve position perturbation (both sides).
        angle_noise_deg: std of the per-valve orientation perturbation (both sides).
        operator_stiffness_scale: multiplies the scripted operator's hand stiffness.
        operator_speed_scale: multiplies the operator's speed (divides move durations).
        valve_friction_scale: multiplies the valves' friction torque.
    """

    seed: int = 0
    position_noise_m: float = 0.0
    angle_noise_deg: float = 0.0
    operator_stiffness_scale: float = 1.0
    operator_speed_scale: float = 1.0
    valve_friction_scale: float = 1.0


def sample_trials(n: int, seed: int = 0, *, nominal_first: bool = False) -> list[TrialParams]:
    """``n`` trials drawn reproducibly from ``seed``.

    Valve poses move by a few millimetres / degrees (a re-placed block, a re-calibrated
    camera), the operator is stiffer or softer and faster or slower by up to ~20-25%, and
    the valves' friction varies by up to ~30%.
    """
    if n < 1:
        raise ValueError(f"need at least one trial, got {n}")
    rng = np.random.default_rng(seed)
    trials = []
    for k in range(n):
        if nominal_first and k == 0:
            trials.append(TrialParams(seed=seed))
            continue
        trials.append(
            TrialParams(
                seed=int(rng.integers(2**31)),
                position_noise_m=0.004,
                angle_noise_deg=3.0,
                operator_stiffness_scale=float(rng.uniform(0.8, 1.25)),
                operator_speed_scale=float(rng.uniform(0.8, 1.2)),
                valve_friction_scale=float(rng.uniform(0.7, 1.3)),
            )
        )
    return trials


def perturb_scene(scene: ValveSceneConfig, trial: TrialParams) -> ValveSceneConfig:
    """A copy of ``scene`` with each valve's pose perturbed as ``trial`` says (and its
    events' times divided by the trial's operator speed scale)."""
    out = copy.deepcopy(scene)
    # Event times are in the nominal script's time: a faster operator meets them sooner.
    for e in out.events:
        e.time_s /= trial.operator_speed_scale
        e.duration_s /= trial.operator_speed_scale
    if trial.position_noise_m == 0 and trial.angle_noise_deg == 0:
        return out
    rng = np.random.default_rng(trial.seed)
    for side in ("local", "remote"):
        for v in _side(out, side).valves:
            v.xyz = (np.asarray(v.xyz) + rng.normal(0, trial.position_noise_m, 3)).tolist()
            v.rpy_deg = (np.asarray(v.rpy_deg) + rng.normal(0, trial.angle_noise_deg, 3)).tolist()
    return out
