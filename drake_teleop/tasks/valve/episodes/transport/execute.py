"""Transporting a recorded valve episode to new layouts of the valve block.

A recorded episode's hand path (the operator's hand target, the action that drove the
local robot, and its gripper command) is relative to the grasps the operator aimed at, in
the local world: the local valves' grasps for a learned mapping, the remote valves'
grasps pulled back through the base transform for the direct baseline
(:func:`~drake_teleop.tasks.valve.script.operator_targets`). A new layout moves the remote
valve block (position and yaw, valves riding on it); its grasps, pulled back the same
way, are where the transported path must go.

Two ways to move the path there:

* **a mapping** (``iterative`` or ``nn``): fitted from the source grasps to the new ones
  with the valve runner's fit settings, evaluated as the playback runs: positions through
  ``phi_x``, orientations through ``g``, velocities through ``J`` (and ``W``), the gripper
  command and the timing unchanged (:class:`~.mapping.MappedHandTargetTrajectory`);
* **the rigid baseline** (MimicGen's per-segment transforms): the path cut at the grasp
  and release events of the gripper command, each segment moved rigidly with the valve it
  acts on (the one grasped at the segment's grasp: the approach before it, the turn after
  it, and the retreat after a release belongs to the next grasp's valve, the last one to
  the last valve), and a linear interpolation of a configurable length inserted between
  consecutive segments, from where the one ends to where the next begins
  (:func:`~.rigid.rigid_path`).

The transported path is then executed in physics: the recorded trial is rebuilt as
``drake-teleop replay`` rebuilds it, as a direct-mapping bilateral run whose local robot
is held by the playback of the transported path
(:class:`~drake_teleop.recording.playback.PlaybackOperator`, the recorded hand's
impedance) and whose remote robot, under the same impedance controller, turns the valves
of the new layout with contact. The direct run is a rigid, known transform between the
local hand and the remote robot, so what moves the motion to the new layout is the
transport alone. Success is the valve task's predicate: every task valve turned at least
:data:`~drake_teleop.tasks.valve.metrics.SUCCESS_ANGLE_DEG`.

The source episode is :mod:`.source`'s, the layouts :mod:`.layouts`',
the mapping :mod:`.mapping`'s and the baseline :mod:`.rigid`'s; this
module executes a transported path. :mod:`.job` runs one (episode, layout,
method) anywhere, a Dask worker included, and :mod:`.run` runs episodes x
layouts x methods, resumes, and writes the summary and the dataset.
"""

from __future__ import annotations

import copy

import numpy as np

from drake_teleop.recording.playback import playback_operator_factory
from drake_teleop.recording.recording_config import RecordConfig
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve.episodes.transport.layouts import Layout, apply_layout
from drake_teleop.tasks.valve.episodes.transport.source import SourceEpisode
from drake_teleop.tasks.valve.experiment_config import OutputConfig
from drake_teleop.tasks.valve.trial import run_trial

__all__ = ["run_config", "run_transported", "target_accel"]


def _max_accel(t: np.ndarray, x: np.ndarray) -> float:
    """The largest norm of the second difference of ``x`` sampled at ``t`` (m/s^2)."""
    if len(t) < 3:
        return 0.0
    v = np.diff(x, axis=0) / np.diff(t)[:, None]
    tm = 0.5 * (t[1:] + t[:-1])
    a = np.diff(v, axis=0) / np.diff(tm)[:, None]
    return float(np.linalg.norm(a, axis=1).max())


def target_accel(trajectory, t_end: float, rate_hz: float = 100.0) -> float:
    """The largest linear acceleration of a hand target (m/s^2): its velocity sampled at
    ``rate_hz`` and differenced once."""
    ts = np.arange(0.0, t_end, 1.0 / rate_hz)
    buf = np.zeros(14)
    v = np.empty((len(ts), 3))
    for i, s in enumerate(ts):
        trajectory.target(float(s), buf)
        v[i] = buf[10:13]
    if len(ts) < 2:
        return 0.0
    return float((np.linalg.norm(np.diff(v, axis=0), axis=1) * rate_hz).max())


def run_config(src: SourceEpisode):
    """The experiment config a transported run uses: the recording's, with the playback
    in the operator's place (no plan, nothing cached, plotted or recorded by the trial
    itself, both sides in one process)."""
    config = copy.deepcopy(src.config)
    config.operator.kind = "ideal"
    config.output = OutputConfig(use_cache=False, plots=False)
    config.record = RecordConfig()
    config.run.parallel_sides = False
    return config


def run_transported(
    src: SourceEpisode,
    layout: Layout,
    trajectory,
    t_done: float,
    *,
    extensions=(),
    progress=None,
):
    """Executes a transported hand path on the rebuilt trial in ``layout`` (the nominal
    scene with its block there, perturbed by the episode's trial as it was): a
    direct-mapping bilateral run, the local hand played back from
    ``trajectory``, the remote robot turning the new layout's valves.

    Returns:
        ``(metrics, logs)`` of :func:`~drake_teleop.tasks.valve.trial.run_trial`, with
        ``max_ee_accel`` (the remote end effector's largest linear acceleration, m/s^2,
        from its logged positions).
    """
    config = run_config(src)

    operator_factory = playback_operator_factory(trajectory, t_done)
    scene = apply_layout(src.nominal, layout)
    metrics, _, logs = run_trial(
        scene,
        "direct",
        src.trial,
        config,
        robots=src.robots,
        mapping=valve_fits.direct_mapping(scene),
        fit_info={},
        t_max=t_done,
        progress=progress,
        operator_factory=operator_factory,
        extensions=extensions,
    )
    metrics["max_ee_accel"] = _max_accel(logs["remote_ee_pose_t"], logs["remote_ee_pose"][:, :3])
    return metrics, logs
