"""``drake-teleop transport``'s run: recorded valve episodes x new layouts x methods, each
transported and executed in physics (:mod:`.job`), in this process or on the
workers of a Dask cluster; a ``summary.json`` and a LeRobot dataset of the transported
episodes, written by this process alone, in the plan's order; a rerun into the same
folder resumes.

The dataset has the recording's format (:mod:`drake_teleop.recording`; no cameras), one
episode per executed run, successful or not. Each episode's metadata line says what
``drake-teleop valve --record`` says about a trial (so ``drake-teleop replay`` rebuilds
and replays it: a direct trial in the new layout driven by the transported hand target),
and under ``transport``: the method, the source dataset and episode, the source and new
layouts, the transport's mapping file (``transport_mappings/episode_<k>.npz``, loadable
with ``load_mapping``) and its fit report, the rigid baseline's segments, ``failed`` and
the failure's cause. A layout that cannot be reached runs nothing and records no episode;
it counts as a failure (``unreachable``) in the summary.

A run is known across commands by its source dataset and episode, its layout's index and
values and its method (:func:`~.job.run_key`): a command into a folder that
holds a transport made with the same sampler options (seed, ranges, jitters, the rigid
baseline's interpolation) runs only the runs the folder lacks and appends their episodes;
other options are refused unless ``force`` replaces the folder's transport.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import shutil
import time
from pathlib import Path

import numpy as np

from drake_teleop.common import interrupt
from drake_teleop.common.dask_cluster import dask_client, warm_up
from drake_teleop.common.io import write_text_atomic
from drake_teleop.common.machine import machine_summary
from drake_teleop.common.out_dir import check_out_dir
from drake_teleop.recording.dataset import EpisodeWriter, open_dataset
from drake_teleop.recording.playback import HandTargetTrajectory
from drake_teleop.tasks.valve.episodes.transport.execute import target_accel
from drake_teleop.tasks.valve.episodes.transport.job import (
    TransportJob,
    run_job,
    run_key,
    source_layout,
)
from drake_teleop.tasks.valve.episodes.transport.layouts import Layout, sample_layouts
from drake_teleop.tasks.valve.episodes.transport.source import (
    BASELINES,
    TransportError,
    load_source,
)
from drake_teleop.tasks.valve.metrics import SUCCESS_ANGLE_DEG

__all__ = ["FIXED_OPTIONS", "TransportOptions", "check_transport_out", "run_transport"]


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


#: The options a resumed transport must share with the one in its folder (what a run's
#: key does not hold), and their command-line names. The episodes, the number of
#: layouts, the methods and the explicit layouts may differ: a rerun adds runs.
FIXED_OPTIONS = {
    "seed": "--seed",
    "xy_range_m": "--xy-range",
    "yaw_range_deg": "--yaw-range-deg",
    "valve_jitter_m": "--valve-jitter",
    "handle_jitter_deg": "--handle-jitter-deg",
    "interp_s": "--interp-s",
}

_MINE = ("summary.json", "dataset")


def check_transport_out(out: Path, root: Path, opts: TransportOptions, *, force: bool = False):
    """Whether a transport of ``root`` with ``opts`` may write into ``out``, before
    anything runs; deletes nothing.

    Returns:
        The summary of the transport in ``out`` that this one resumes, or ``None`` (a new
        or empty folder, or ``force``).

    Raises:
        TransportError: ``out`` cannot be written; it is not empty and holds no transport
            (without ``force``); its ``summary.json`` cannot be read, or was made from
            another dataset or with other :data:`FIXED_OPTIONS` (without ``force``);
            with ``force``, it holds files other than a transport's.
    """
    out = Path(out)
    check_out_dir(out, error=TransportError)
    if not out.is_dir() or not any(out.iterdir()):
        return None
    if force:
        others = sorted(p.name for p in out.iterdir() if p.name not in _MINE)
        if others:
            raise TransportError(
                f"--out {out}: --force replaces only a transport's summary.json and dataset/, "
                f"and the folder holds {others[0]}"
            )
        return None
    again = "name a new --out, or pass --force to replace it"
    path = out / "summary.json"
    if not path.is_file():
        raise TransportError(
            f"--out {out}: the folder is not empty and holds no transport (no summary.json); "
            "name a new one or pass --force"
        )
    try:
        saved = json.loads(path.read_text())
        saved_opts, saved_root = saved["options"], saved["dataset"]
        saved["entries"], saved["sources"]  # noqa: B018 (read to check they are there)
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as e:
        raise TransportError(f"--out {out}: {path.name} cannot be read ({e}); {again}") from None
    if Path(saved_root).resolve() != Path(root).resolve():
        raise TransportError(
            f"--out {out} holds a transport of another dataset ({saved_root}); {again}"
        )
    mine = dataclasses.asdict(opts)
    for key, flag in FIXED_OPTIONS.items():
        if saved_opts.get(key) != mine[key]:
            raise TransportError(
                f"--out {out} holds a transport made with {flag} {saved_opts.get(key)} (this "
                f"command: {mine[key]}); rerun with its options to resume it, or {again}"
            )
    return saved


def _clear(out: Path) -> None:
    for name in _MINE:
        p = out / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


class _DatasetOut:
    """The transport's dataset, opened at the first episode to save (a new one, or the
    folder's to append to), written by the command's process alone."""

    def __init__(self, root: Path, fps: int, robot_type: str):
        self.root = Path(root)
        self.fps = fps
        self.robot_type = robot_type
        self.writer: EpisodeWriter | None = None
        self.features: dict | None = None

    def save(self, episode: dict, entry: dict) -> None:
        """Saves a run's episode; its index (and mapping file) go into ``entry``."""
        if self.writer is None:
            # A copy: LeRobot adds its video settings to the dict it is given.
            dataset = open_dataset(
                self.root,
                copy.deepcopy(episode["features"]),
                self.fps,
                robot_type=self.robot_type,
                option="--out",
            )
            self.writer = EpisodeWriter(dataset)
            self.features = episode["features"]
        elif episode["features"] != self.features:
            # Every run builds the same diagram: features that differ are a bug.
            raise RuntimeError("a transported run's recorded features differ from the first's")
        # The episode's index once saved: the transport's mapping file is named by it.
        index = int(self.writer.dataset.meta.total_episodes)
        if episode["mapping"] is not None:
            rel = f"transport_mappings/episode_{index:06d}.npz"
            (self.root / rel).parent.mkdir(parents=True, exist_ok=True)
            episode["mapping"].save(self.root / rel)
            episode["metadata"]["transport"]["mapping_file"] = rel
            entry["transport_mapping_file"] = rel
        self.writer.start(episode["task"])
        for t, frame in episode["frames"]:
            self.writer.add(t, frame)
        entry["dataset_episode"] = self.writer.save(episode["metadata"], episode["trial_mapping"])

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


def _in_process(jobs, sources, interp_s):
    for job in jobs:
        if interrupt.requested():
            return
        yield job, run_job(sources[job.source], job, interp_s)


class _OnDask:
    """The jobs' results in the jobs' order, from a Dask cluster's workers (iterate once,
    then :meth:`close`); on a stop request (read every 0.1 s) the runs not finished are
    cancelled and the finished ones come, in order, gaps skipped.

    Made, it holds a client: an unreachable scheduler is refused before anything runs.
    """

    def __init__(self, jobs, sources, interp_s, workers, address):
        self.jobs, self.sources, self.interp_s = jobs, sources, interp_s
        try:
            self.client, self.cluster = dask_client(workers, address)
        except OSError as e:
            raise TransportError(
                f"--address {address}: cannot reach the Dask scheduler ({e})"
            ) from None

    def __iter__(self):
        from distributed import as_completed

        client, jobs = self.client, self.jobs
        client.run(warm_up)
        shared = client.scatter(list(self.sources))
        futures = [
            client.submit(run_job, shared[job.source], job, self.interp_s, pure=False)
            for job in jobs
        ]
        order = {f.key: i for i, f in enumerate(futures)}
        done: dict[int, dict] = {}
        next_i = 0
        pending = as_completed(futures)
        # Polled rather than iterated, so that a stop request is read while every worker
        # is inside a run.
        while not pending.is_empty() and not interrupt.requested():
            batch = pending.next_batch(block=False)
            if not batch:
                time.sleep(0.1)
            for f in batch:
                if f.status != "finished" and interrupt.requested():
                    continue  # a worker stopped by the same signal
                done[order[f.key]] = f.result()
            while next_i in done:
                yield jobs[next_i], done.pop(next_i)
                next_i += 1
        if interrupt.requested():
            client.cancel(futures)
            for i in sorted(done):
                yield jobs[i], done[i]

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def run_transport(
    root: Path,
    out: Path,
    opts: TransportOptions,
    *,
    force: bool = False,
    workers: int = 1,
    address: str | None = None,
    progress: bool = False,
    log=print,
) -> dict:
    """Transports the episodes of the dataset at ``root`` as ``opts`` says, into ``out``
    (``summary.json`` and ``dataset/``), or resumes the transport there; returns the
    summary.

    The summary covers every run in the folder (those of earlier commands too), sorted
    by source episode and layout; ``complete`` says whether every run of this command's
    plan is done, ``this_command`` how many it planned, found done and ran.

    Args:
        root: the source dataset.
        out: the output folder (see :func:`check_transport_out`).
        opts: what to run.
        force: replace the transport in ``out`` rather than resume it.
        workers: with ``1`` (and no ``address``) the runs go one after the other in this
            process; more: on a local Dask cluster of this many worker processes.
        address: an existing Dask scheduler to run on (``workers`` is then ignored).
        progress: a progress bar over the runs (on standard error, when it is a terminal).
        log: where each run's one line goes.

    Raises:
        TransportError, DatasetError: a dataset or episode that cannot be transported,
            layouts the sampler cannot find, an ``out`` that cannot be resumed, a
            scheduler that cannot be reached (before anything runs).
    """
    from tqdm import tqdm

    out, root = Path(out), Path(root)
    wall0 = time.perf_counter()
    prior = check_transport_out(out, root, opts, force=force)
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
        plans.append(layouts + list(opts.extra_layouts))
    fps = {src.fps for src in sources}
    if len(fps) != 1:
        raise TransportError(f"the episodes were recorded at several rates {sorted(fps)}")
    jobs = [
        TransportJob(i, j, layout, name)
        for i, layouts in enumerate(plans)
        for j, layout in enumerate(layouts)
        for name in names
    ]
    dataset_id = str(root.resolve())

    def key(episode: int, j: int, layout: dict, name: str) -> str:
        return run_key(dataset_id, episode, j, layout, name)

    def job_key(job: TransportJob) -> str:
        return key(sources[job.source].episode, job.layout_index,
                   dataclasses.asdict(job.layout), job.method)  # fmt: skip

    runs: dict[str, tuple[str, dict]] = {}
    source_info: list[dict] = []
    entry_names = list(names)
    if prior is not None:
        source_info = list(prior["sources"])
        for name, e in prior["entries"].items():
            for r in e["runs"]:
                runs[key(r["source_episode"], r["layout_index"], r["layout"], name)] = (name, r)
        entry_names = list(prior["entries"]) + [n for n in names if n not in prior["entries"]]
    for src in sources:
        if any(s["episode"] == src.episode for s in source_info):
            continue
        recorded = HandTargetTrajectory(src.t, src.poses, src.widths)
        source_info.append(
            {
                "dataset": str(src.root),
                "episode": src.episode,
                "method": src.method,
                "layout": source_layout(src),
                "recorded_success": bool(src.metadata.get("success")),
                "max_target_accel": target_accel(recorded, src.t_done),
            }
        )
    todo = [job for job in jobs if job_key(job) not in runs]
    in_process = workers <= 1 and not address
    stats = {
        "planned": len(jobs),
        "already_done": len(jobs) - len(todo),
        "ran": 0,
        "workers": "in-process" if in_process else (None if address else workers),
        "address": address,
    }
    layout_text = "one process" if in_process else f"Dask workers ({address or workers})"

    def write(complete: bool) -> dict:
        rank = {s["episode"]: i for i, s in enumerate(source_info)}
        by_name: dict[str, list[dict]] = {n: [] for n in entry_names}
        for name, r in runs.values():
            by_name[name].append(r)
        for rs in by_name.values():
            rs.sort(key=lambda r: (rank[r["source_episode"]], r["layout_index"],
                                   json.dumps(r["layout"], sort_keys=True)))  # fmt: skip
        summary = {
            "dataset": str(root),
            "out": str(out),
            "complete": complete,
            "success_angle_deg": SUCCESS_ANGLE_DEG,
            "seed": opts.seed,
            "options": {**dataclasses.asdict(opts)},
            "sources": source_info,
            "entries": {n: _entry_summary(n, rs) for n, rs in by_name.items()},
            "this_command": stats,
            "wall_time_s": time.perf_counter() - wall0,
            "machine": machine_summary(layout_text),
        }
        text = json.dumps(summary, indent=2, default=float) + "\n"
        write_text_atomic(out / "summary.json", text)
        return summary

    if in_process or not todo:  # nothing to run: no cluster either
        results = _in_process(todo, sources, opts.interp_s)
    else:
        results = _OnDask(todo, sources, opts.interp_s, workers, address)
    r = sources[0].robots
    dataset = _DatasetOut(
        out / "dataset", int(fps.pop()), robot_type=f"{r['local'].name}/{r['remote'].name}"
    )
    failed = 0
    bar = None
    try:
        with contextlib.closing(results):
            # Only now, the plan made and the cluster there: a bad DATASET, option or
            # --address replaces nothing.
            if force:
                _clear(out)
            out.mkdir(parents=True, exist_ok=True)
            bar = tqdm(
                total=len(todo), desc="transport", unit="run", disable=None if progress else True
            )
            for job, result in results:
                if result["stopped"]:
                    continue  # cut short by the stop request: not a result
                entry = result["entry"]
                if result["episode"] is not None:
                    dataset.save(result["episode"], entry)
                elif "max_ee_accel" in entry:
                    entry["dataset_episode"] = None  # executed, but no frame came
                runs[job_key(job)] = (job.method, entry)
                stats["ran"] += 1
                failed += not entry["success"]
                line = "ok" if entry["success"] else f"FAILED ({entry['cause']})"
                with tqdm.external_write_mode():
                    log(
                        f"episode {sources[job.source].episode} layout {job.layout_index} "
                        f"{job.method}: {line}"
                        + (
                            f", {entry['wall_s']:.0f} s, largest ee acceleration "
                            f"{entry['max_ee_accel']:.2f} m/s^2"
                            if "max_ee_accel" in entry
                            else ""
                        )
                    )
                bar.set_postfix_str(f"done {stats['ran']}, failed {failed}")
                bar.update(1)
                # What ran so far survives a stop (complete: false).
                write(complete=False)
    finally:
        if bar is not None:
            bar.close()
        dataset.close()
    complete = all(job_key(job) in runs for job in jobs)
    return write(complete=complete and not interrupt.requested())


def _entry_summary(name: str, runs: list[dict]) -> dict:
    causes: dict = {}
    for r in runs:
        if not r["success"]:
            causes[r["cause"]] = causes.get(r["cause"], 0) + 1
    ran = [r for r in runs if "max_ee_accel" in r]
    return {
        "kind": "baseline" if name in BASELINES else "mapping",
        "layouts_tried": len(runs),
        "successes": sum(r["success"] for r in runs),
        "success_rate": float(np.mean([r["success"] for r in runs])) if runs else None,
        "failures_by_cause": causes,
        "max_ee_accel": max((r["max_ee_accel"] for r in ran), default=None),
        "median_max_ee_accel": float(np.median([r["max_ee_accel"] for r in ran])) if ran else None,
        "max_target_accel": max((r["max_target_accel"] for r in ran), default=None),
        "runs": runs,
    }
