"""Trials of the valve experiment: what changes between the runs of a study."""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
import copy
import itertools
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from drake_teleop.common.plan import Plan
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


def iter_trials(seed: int = 0, *, nominal_first: bool = False) -> Iterator[TrialParams]:
    """The trials drawn from ``seed``, one at a time, without end: trial ``k`` is the same
    for any count, so a caller takes what it needs (nothing is built for the rest)."""
    rng = np.random.default_rng(seed)
    for k in itertools.count():
        if nominal_first and k == 0:
            yield TrialParams(seed=seed)
            continue
        yield TrialParams(
            seed=int(rng.integers(2**31)),
            position_noise_m=0.004,
            angle_noise_deg=3.0,
            operator_stiffness_scale=float(rng.uniform(0.8, 1.25)),
            operator_speed_scale=float(rng.uniform(0.8, 1.2)),
            valve_friction_scale=float(rng.uniform(0.7, 1.3)),
        )


def sample_trials(n: int, seed: int = 0, *, nominal_first: bool = False) -> list[TrialParams]:
    """``n`` trials drawn reproducibly from ``seed``.

    Valve poses move by a few millimetres / degrees (a re-placed block, a re-calibrated
    camera), the operator is stiffer or softer and faster or slower by up to ~20-25%, and
    the valves' friction varies by up to ~30%.
    """
    if n < 1:
        raise ValueError(f"need at least one trial, got {n}")
    return list(itertools.islice(iter_trials(seed, nominal_first=nominal_first), n))


def trial_at(k: int, seed: int = 0) -> TrialParams:
    """Trial ``k`` of ``sample_trials(n, seed)`` (any ``n > k``), without the others' list."""
    return next(itertools.islice(iter_trials(seed), k, None))


#: Simulated seconds a trial takes per valve it turns: the four-valve trials of the
#: default scene run 47-56 simulated s (BENCHMARKS.md), ~14 s a valve.
SIMULATED_S_PER_VALVE = 14.0
#: Wall seconds per simulated second of a valve trial, one process: real-time factors of
#: 0.99-1.6 on the development machines (BENCHMARKS.md, "Trial real-time factors").
WALL_S_PER_SIMULATED_S = 1.0
#: The most simulated seconds of trials one ``drake-teleop valve`` run plans without
#: ``--no-limits``: ~12 days on one core, 6,000 four-valve trials (the paper ran 10 a
#: method); a larger study is a sweep's, on a cluster.
VALVE_LIMIT_SIMULATED_S = 1e6
VALVE_LIMIT_WHY = "about 12 days on one core; a larger study is drake-teleop sweep's"


def trials_plan(
    what: str, trials: int, valves: int, *, limit: float, why: str, workers: int = 1
) -> Plan:
    """The :class:`~drake_teleop.common.plan.Plan` of ``trials`` trials of ``valves``
    valves each, run ``workers`` at a time.

    Args:
        what: the inputs, as the user gave them (``"--trials 2 x 3 methods"``).
        trials: how many trials in all.
        valves: valves each trial turns.
        limit: the most simulated seconds allowed.
        why: the limit's reason, for the error.
        workers: trials run at once.
    """
    simulated = float(trials) * valves * SIMULATED_S_PER_VALVE
    per_worker = f" on {workers} workers" if workers > 1 else ""
    return Plan(
        what=f"{what} = {trials:,} trial(s) of {valves} valve(s)",
        amount=simulated,
        unit="simulated s",
        limit=limit,
        why=why,
        wall_s=simulated * WALL_S_PER_SIMULATED_S / max(1, workers),
        rate=f"at ~{WALL_S_PER_SIMULATED_S:g} wall s per simulated s{per_worker}, plus the fits",
    )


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
