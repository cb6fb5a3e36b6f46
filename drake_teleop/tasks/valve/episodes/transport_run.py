"""``drake-teleop transport``'s run: recorded valve episodes x new layouts x methods, each
transported (:mod:`.transport`), executed in physics and judged; a ``summary.json`` and a
LeRobot dataset of the transported episodes.

The dataset has the recording's format (:mod:`drake_teleop.recording`; no cameras), one
episode per executed run, successful or not. Each episode's metadata line says what
``drake-teleop valve --record`` says about a trial (so ``drake-teleop replay`` rebuilds
and replays it: a direct trial in the new layout driven by the transported hand target),
and under ``transport``: the method, the source dataset and episode, the source and new
layouts, the transport's mapping file (``transport_mappings/episode_<k>.npz``, loadable
with ``load_mapping``) and its fit report, the rigid baseline's segments, ``failed`` and
the failure's cause. A layout that cannot be reached runs nothing and records no episode;
it counts as a failure (``unreachable``) in the summary.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from drake_teleop.common.io import write_text_atomic
from drake_teleop.common.machine import machine_summary
from drake_teleop.recording.playback import HandTargetTrajectory
from drake_teleop.recording.recording_config import RecordConfig
from drake_teleop.recording.session import Recording
from drake_teleop.tasks.valve.episodes.record import episode_metadata
from drake_teleop.tasks.valve.episodes.transport import (
    Layout,
    MappedHandTargetTrajectory,
    SourceEpisode,
    TransportError,
    apply_layout,
    check_layout,
    fit_transport,
    layout_poses,
    layout_targets,
    load_source,
    rigid_path,
    run_config,
    run_transported,
    sample_layouts,
    target_accel,
)
from drake_teleop.tasks.valve.fits import direct_mapping
from drake_teleop.tasks.valve.metrics import SUCCESS_ANGLE_DEG
from drake_teleop.tasks.valve.scene.config import SceneError
from drake_teleop.tasks.valve.scene.geometry import grasp_transforms

__all__ = ["TransportOptions", "run_transport"]


@dataclasses.dataclass
class TransportOptions:
    """What ``drake-teleop transport`` runs.

    Attributes:
        episodes: the source episodes.
        layouts: how many layouts to sample per episode.
        seed: the sampler's seed.
        methods: mapping methods (``iterative``, ``nn``).
        baselines: baselines (``rigid``).
        interp_s: the rigid baseline's interpolation between segments (s).
        xy_range_m, yaw_range_deg: the sampler's ranges about the source block.
        valve_jitter_m, handle_jitter_deg: the sampler's per-valve moves on the block.
        extra_layouts: layouts given explicitly, after the sampled ones.
    """

    episodes: list[int] = dataclasses.field(default_factory=lambda: [0])
    layouts: int = 10
    seed: int = 0
    methods: list[str] = dataclasses.field(default_factory=lambda: ["iterative"])
    baselines: list[str] = dataclasses.field(default_factory=list)
    interp_s: float = 0.25
    xy_range_m: float = 0.08
    yaw_range_deg: float = 25.0
    valve_jitter_m: float = 0.0
    handle_jitter_deg: float = 0.0
    extra_layouts: list[Layout] = dataclasses.field(default_factory=list)


def _source_layout(src: SourceEpisode) -> dict:
    b = src.scene.remote.block
    return {"xyz": list(b.xyz), "yaw_deg": float(b.rpy_deg[2])}


def _cause(metrics: dict) -> str | None:
    if metrics.get("all_remote_turned"):
        return None
    if not metrics.get("complete", True):
        return "incomplete"
    return "valve_not_turned"


def run_transport(root: Path, out: Path, opts: TransportOptions, *, log=print) -> dict:
    """Transports the episodes of the dataset at ``root`` as ``opts`` says, into ``out``
    (``summary.json`` and ``dataset/``); returns the summary.

    Raises:
        TransportError, DatasetError: a dataset or episode that cannot be transported, or
            layouts the sampler cannot find (before anything runs).
    """
    out = Path(out)
    wall0 = time.perf_counter()
    sources = [load_source(root, k) for k in opts.episodes]
    names = list(opts.methods) + list(opts.baselines)
    plans = []
    for src in sources:
        layouts = sample_layouts(
            src,
            opts.layouts,
            opts.seed,
            xy_range_m=opts.xy_range_m,
            yaw_range_deg=opts.yaw_range_deg,
            valve_jitter_m=opts.valve_jitter_m,
            handle_jitter_deg=opts.handle_jitter_deg,
        )
        plans.append((src, layouts + list(opts.extra_layouts)))
    fps = {src.fps for src in sources}
    if len(fps) != 1:
        raise TransportError(f"the episodes were recorded at several rates {sorted(fps)}")
    out.mkdir(parents=True, exist_ok=True)
    r = sources[0].robots
    recording = Recording(
        RecordConfig(enabled=True, rate_hz=float(fps.pop())),
        out / "dataset",
        option="--out",
        robot_type=f"{r['local'].name}/{r['remote'].name}",
    )
    runs = {name: [] for name in names}
    source_info = []

    def write(complete: bool) -> dict:
        summary = {
            "dataset": str(root),
            "out": str(out),
            "complete": complete,
            "success_angle_deg": SUCCESS_ANGLE_DEG,
            "seed": opts.seed,
            "options": {**dataclasses.asdict(opts)},
            "sources": source_info,
            "entries": {name: _entry_summary(name, opts, runs[name]) for name in names},
            "wall_time_s": time.perf_counter() - wall0,
            "machine": machine_summary("one process"),
        }
        text = json.dumps(summary, indent=2, default=float) + "\n"
        write_text_atomic(out / "summary.json", text)
        return summary

    try:
        for src, layouts in plans:
            recorded = HandTargetTrajectory(src.t, src.poses, src.widths)
            source_info.append(
                {
                    "dataset": str(src.root),
                    "episode": src.episode,
                    "method": src.method,
                    "layout": _source_layout(src),
                    "recorded_success": bool(src.metadata.get("success")),
                    "max_target_accel": target_accel(recorded, src.t_done),
                }
            )
            for j, layout in enumerate(layouts):
                for name in names:
                    entry = _run_one(src, recorded, j, layout, name, opts, recording)
                    runs[name].append(entry)
                    line = "ok" if entry["success"] else f"FAILED ({entry['cause']})"
                    log(
                        f"episode {src.episode} layout {j} {name}: {line}"
                        + (
                            f", {entry['wall_s']:.0f} s, largest ee acceleration "
                            f"{entry['max_ee_accel']:.2f} m/s^2"
                            if "max_ee_accel" in entry
                            else ""
                        )
                    )
                    # What ran so far survives a stop (complete: false).
                    write(complete=False)
    finally:
        recording.close()
    summary = write(complete=True)
    return summary


def _entry_summary(name: str, opts: TransportOptions, runs: list[dict]) -> dict:
    causes: dict = {}
    for r in runs:
        if not r["success"]:
            causes[r["cause"]] = causes.get(r["cause"], 0) + 1
    ran = [r for r in runs if "max_ee_accel" in r]
    return {
        "kind": "baseline" if name in opts.baselines else "mapping",
        "layouts_tried": len(runs),
        "successes": sum(r["success"] for r in runs),
        "success_rate": float(np.mean([r["success"] for r in runs])) if runs else None,
        "failures_by_cause": causes,
        "max_ee_accel": max((r["max_ee_accel"] for r in ran), default=None),
        "median_max_ee_accel": float(np.median([r["max_ee_accel"] for r in ran])) if ran else None,
        "max_target_accel": max((r["max_target_accel"] for r in ran), default=None),
        "runs": runs,
    }


def _run_one(src, recorded, j: int, layout: Layout, name: str, opts, recording) -> dict:
    entry = {
        "source_episode": src.episode,
        "layout_index": j,
        "layout": dataclasses.asdict(layout),
        "success": False,
        "cause": None,
    }
    new = apply_layout(src.scene, layout)
    try:
        check_layout(src, layout)
    except SceneError as e:
        entry["cause"] = "unreachable"
        entry["error"] = str(e)
        return entry
    new_targets = layout_targets(new, "direct")
    transport: dict = {"method": name}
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
                interp_s=opts.interp_s,
                fps=src.fps,
            )
        except TransportError as e:
            entry["cause"] = "no_grasp_event"
            entry["error"] = str(e)
            return entry
        trajectory = HandTargetTrajectory(path["t"], path["poses"], path["widths"])
        t_done = src.t_done + path["inserted_s"]
        transport.update(
            segments=path["segments"], interp_s=opts.interp_s, inserted_s=path["inserted_s"]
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
    ext = recording.extension(
        f"turn {n_valves} valve(s) by a quarter turn each (transported: {name})",
        joint_names={side: list(rb.arm_joints) for side, rb in src.robots.items()},
        look_at=look_at,
        wrist_frame=src.robots["remote"].end_effector_frame,
    )
    t1 = time.perf_counter()
    try:
        metrics, _ = run_transported(src, layout, trajectory, t_done, extensions=[ext])
    except Exception as e:  # one run's failure is recorded; the others go on
        recording.discard()
        entry["cause"] = "simulation_error"
        entry["error"] = f"{type(e).__name__}: {' '.join(str(e).split())}"
        return entry
    entry["wall_s"] = time.perf_counter() - t1
    entry["success"] = bool(metrics.get("all_remote_turned"))
    entry["cause"] = _cause(metrics)
    entry["max_ee_accel"] = metrics["max_ee_accel"]
    entry["max_target_accel"] = target_accel(trajectory, t_done)
    entry["remote_valve_angles_deg"] = metrics.get("remote_valve_angles_deg")
    entry["sim_time_s"] = metrics.get("sim_time_s")
    transport.update(
        source={"dataset": str(src.root), "episode": src.episode},
        source_layout=_source_layout(src),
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
    # The episode's index once saved: the transport's mapping file is named by it.
    index = int(recording.writer.dataset.meta.total_episodes)
    if mapping is not None:
        rel = f"transport_mappings/episode_{index:06d}.npz"
        (recording.root / rel).parent.mkdir(parents=True, exist_ok=True)
        mapping.save(recording.root / rel)
        transport["mapping_file"] = rel
        entry["transport_mapping_file"] = rel
    # The trial's own mapping (what replay rebuilds it with) is the direct one.
    entry["dataset_episode"] = recording.end(meta, keep=True, mapping=direct_mapping(new))
    return entry
