"""One run of ``drake-teleop transport``: a source episode's hand path transported to one
layout by one method or baseline, executed in physics and judged.

:func:`run_job` needs nothing but its arguments (the source episode travels with it) and
writes nothing: it returns the run's summary entry and, when the run executed, the
episode to save (its frames, as the recorder sampled them, its metadata, its mappings).
So it runs the same in the command's process and on a Dask worker, and the command's
process alone writes the dataset (:mod:`.run`).
"""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np

from drake_teleop.common import interrupt
from drake_teleop.recording.playback import HandTargetTrajectory
from drake_teleop.recording.recorder import RecordingExtension
from drake_teleop.recording.recording_config import RecordConfig
from drake_teleop.tasks.valve.episodes.record import episode_metadata
from drake_teleop.tasks.valve.episodes.transport.execute import (
    run_config,
    run_transported,
    target_accel,
)
from drake_teleop.tasks.valve.episodes.transport.layouts import (
    Layout,
    apply_layout,
    check_layout,
    layout_poses,
    layout_targets,
)
from drake_teleop.tasks.valve.episodes.transport.mapping import (
    MappedHandTargetTrajectory,
    fit_transport,
)
from drake_teleop.tasks.valve.episodes.transport.rigid import rigid_path
from drake_teleop.tasks.valve.episodes.transport.source import SourceEpisode, TransportError
from drake_teleop.tasks.valve.fits import direct_mapping
from drake_teleop.tasks.valve.scene.config import SceneError
from drake_teleop.tasks.valve.scene.geometry import grasp_transforms

__all__ = ["TransportJob", "run_job", "run_key", "source_layout"]


@dataclasses.dataclass
class TransportJob:
    """One run: a source episode, a layout, a method or baseline.

    Attributes:
        source: the source's position in the command's list of episodes.
        layout_index: the layout's position in the episode's layouts (sampled, then
            given).
        layout: the layout.
        method: ``iterative``, ``nn`` or ``rigid``.
    """

    source: int
    layout_index: int
    layout: Layout
    method: str


def run_key(dataset: str, episode: int, layout_index: int, layout: dict, method: str) -> str:
    """What identifies a run across commands into one ``--out``: the source dataset and
    episode, the layout's index and values, the method."""
    return json.dumps(
        [str(dataset), int(episode), int(layout_index), layout, method], sort_keys=True
    )


def source_layout(src: SourceEpisode) -> dict:
    """The source episode's layout: its remote block's centre and yaw."""
    b = src.scene.remote.block
    return {"xyz": list(b.xyz), "yaw_deg": float(b.rpy_deg[2])}


def _cause(metrics: dict) -> str | None:
    if metrics.get("all_remote_turned"):
        return None
    if not metrics.get("complete", True):
        return "incomplete"
    return "valve_not_turned"


def run_job(src: SourceEpisode, job: TransportJob, interp_s: float = 0.25) -> dict:
    """Transports ``src`` as ``job`` says and executes it.

    Args:
        src: the source episode.
        job: the layout and method.
        interp_s: the rigid baseline's interpolation between segments (s).

    Returns:
        ``{"entry": the run's summary entry, "episode": None or {"task", "features",
        "frames": [(t, frame)], "metadata", "mapping": the transport's mapping or None,
        "trial_mapping": the trial's (direct) mapping}, "stopped": bool}``: no episode
        when nothing executed (an unreachable layout, no grasp event, a simulation that
        raised); ``stopped``: a stop request ended the run part-way (it is not a result).
    """
    layout, name, j = job.layout, job.method, job.layout_index
    entry = {
        "source_episode": src.episode,
        "layout_index": j,
        "layout": dataclasses.asdict(layout),
        "success": False,
        "cause": None,
    }
    result = {"entry": entry, "episode": None, "stopped": False}
    new = apply_layout(src.scene, layout)
    try:
        check_layout(src, layout)
    except SceneError as e:
        entry["cause"] = "unreachable"
        entry["error"] = str(e)
        return result
    new_targets = layout_targets(new, "direct")
    transport: dict = {"method": name}
    recorded = HandTargetTrajectory(src.t, src.poses, src.widths)
    t0 = time.perf_counter()
    mapping = None
    if name == "rigid":
        try:
            path = rigid_path(
                src.t,
                src.poses,
                src.widths,
                layout_targets(src.scene, src.method),
                new_targets,
                interp_s=interp_s,
                fps=src.fps,
            )
        except TransportError as e:
            entry["cause"] = "no_grasp_event"
            entry["error"] = str(e)
            return result
        trajectory = HandTargetTrajectory(path["t"], path["poses"], path["widths"])
        t_done = src.t_done + path["inserted_s"]
        transport.update(
            segments=path["segments"], interp_s=interp_s, inserted_s=path["inserted_s"]
        )
    else:
        mapping = fit_transport(
            name, layout_poses(src.scene, src.method), layout_poses(new, "direct"), src.config
        )
        report = mapping.fit_report
        transport["fit"] = None if report is None else report.to_dict()
        entry["fit_converged"] = None if report is None else bool(report.converged)
        trajectory = MappedHandTargetTrajectory(recorded, mapping)
        t_done = src.t_done
    entry["fit_wall_s"] = time.perf_counter() - t0
    n_valves = src.config.scene.valves or len(new.remote.valves)
    look_at = {
        side: np.mean([X.translation() for X in grasp_transforms(new, side)], axis=0)
        for side in ("local", "remote")
    }
    frames: list = []
    ext = RecordingExtension(
        RecordConfig(enabled=True, rate_hz=float(src.fps)),
        lambda t, frame: frames.append((t, frame)),
        joint_names={side: list(rb.arm_joints) for side, rb in src.robots.items()},
        look_at=look_at,
        wrist_frame=src.robots["remote"].end_effector_frame,
    )
    t1 = time.perf_counter()
    try:
        metrics, _ = run_transported(src, layout, trajectory, t_done, extensions=[ext])
    except Exception as e:  # one run's failure is recorded; the others go on
        entry["cause"] = "simulation_error"
        entry["error"] = f"{type(e).__name__}: {' '.join(str(e).split())}"
        return result
    if interrupt.requested() and not metrics.get("complete", True):
        result["stopped"] = True
        return result
    entry["wall_s"] = time.perf_counter() - t1
    entry["success"] = bool(metrics.get("all_remote_turned"))
    entry["cause"] = _cause(metrics)
    entry["max_ee_accel"] = metrics["max_ee_accel"]
    entry["max_target_accel"] = target_accel(trajectory, t_done)
    entry["remote_valve_angles_deg"] = metrics.get("remote_valve_angles_deg")
    entry["sim_time_s"] = metrics.get("sim_time_s")
    transport.update(
        source={"dataset": str(src.root), "episode": src.episode},
        source_layout=source_layout(src),
        layout=dataclasses.asdict(layout),
        layout_index=j,
        failed=not entry["success"],
        failure_cause=entry["cause"],
    )
    # The nominal scene in the new layout and the recorded trial: what replay rebuilds.
    meta = episode_metadata(
        run_config(src),
        "direct",
        src.episode,
        src.trial,
        src.robots,
        metrics,
        scene=apply_layout(src.nominal, layout),
    )
    meta["source"] = "transport"
    meta["transport"] = transport
    if frames:
        result["episode"] = {
            "task": f"turn {n_valves} valve(s) by a quarter turn each (transported: {name})",
            "features": ext.layout.features(),
            "frames": frames,
            "metadata": meta,
            "mapping": mapping,
            # The trial's own mapping (what replay rebuilds it with) is the direct one.
            "trial_mapping": direct_mapping(new),
        }
    return result
