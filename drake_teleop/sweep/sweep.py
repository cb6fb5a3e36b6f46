"""Studies at scale: a sweep's trials on a Dask cluster, results as they finish, resume.

Each trial is one ``run_experiment`` call for one method, grid point and trial index (a
pick-and-place sweep's: one :func:`~drake_teleop.tasks.pick_trials.run_task_trials` call of
one trial), in a folder of its own, run as a task on a Dask worker process (a ``LocalCluster`` of
``workers`` processes by default, an existing scheduler when given its address). The
client appends one row per finished trial to ``results.csv`` and ``results.parquet``;
rerunning into the same folder skips the trials whose rows exist. NN mappings are fitted
once per scene variant (scene, trial perturbation, fit options) in a task of their own that
fills the shared mapping cache, and the trials that need them wait on it.

Why Dask (``distributed``) rather than Ray: it is pure Python (small wheels, no daemon),
its ``LocalCluster`` starts worker processes in seconds, and a cluster is ``dask
scheduler`` plus ``dask worker ADDRESS`` on each machine; ``as_completed`` gives rows as
trials finish and task dependencies give the once-per-variant NN fits.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import os
import shutil
import time
import traceback
from pathlib import Path

from drake_teleop.common import interrupt
from drake_teleop.common.dask_cluster import dask_client, warm_up
from drake_teleop.sweep.results import (
    Results,
    check_folder,
    write_aggregate,
)
from drake_teleop.sweep.sweep_config import SweepSpec
from drake_teleop.tasks.pick import trials as pick_trials
from drake_teleop.tasks.schema import load_task, task_path
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.experiment import run_experiment
from drake_teleop.tasks.valve.experiment_config import (
    IterativeFitConfig,
    NNFitConfig,
    fit_overrides,
)
from drake_teleop.tasks.valve.trial import fit_scene_mapping

# ----------------------------------------------------------------------------------------
# Tasks


def _trial_id(task: dict) -> str:
    key = {k: task[k] for k in ("scene", "method", "point", "trial", "seed", "trials", "valves")}
    blob = json.dumps(key, sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def expand(spec: SweepSpec) -> list[dict]:
    """The sweep's trials, in a stable order: scene (task), method, grid point, trial index.

    Each task of a valve sweep holds its trial's whole ``config``
    (:class:`~drake_teleop.tasks.valve.experiment_config.ValveExperimentConfig`, the
    output folder set when it runs) and, in ``fit_options``, its method's fit settings
    that differ from the defaults; each of a pick-and-place sweep its trial's
    :class:`~drake_teleop.tasks.pick_trials.TaskTrialParams` (``pick``, as a dict; its
    ``config`` is ``None``).
    """
    if spec.runner == "pick":
        return _expand_pick(spec)
    tasks = []
    for scene in spec.scenes:
        for method in spec.methods:
            for point in spec.points(method):
                config = spec.config(scene, method, point)
                fit = {
                    "iterative": fit_overrides(config.fit.iterative, IterativeFitConfig()),
                    "nn": fit_overrides(config.fit.nn, NNFitConfig()),
                }
                for k in range(spec.trials):
                    task = {
                        "sweep": spec.name,
                        "scene": scene,
                        "method": method,
                        "point": point,
                        "trial": k,
                        "seed": spec.seed,
                        "trials": spec.trials,
                        "valves": spec.valves,
                        "config": config,
                        "fit_options": {method: fit[method]} if method in fit else {method: {}},
                    }
                    task["trial_id"] = _trial_id(task)
                    tasks.append(task)
    return tasks


def _expand_pick(spec: SweepSpec) -> list[dict]:
    tasks = []
    for ref in spec.scenes:
        for method in spec.methods:
            for point in spec.points(method):
                for k in range(spec.trials):
                    task = {
                        "sweep": spec.name,
                        "runner": "pick",
                        "scene": ref,
                        "method": method,
                        "point": point,
                        "trial": k,
                        "seed": spec.seed,
                        "trials": spec.trials,
                        "valves": None,
                        "config": None,
                        "pick": dataclasses.asdict(spec.pick_trial(point, k)),
                        "fit_options": {method: {}},
                    }
                    task["trial_id"] = _trial_id(task)
                    tasks.append(task)
    return tasks


def _fit_key(task: dict) -> str | None:
    """Tasks with the same key share one NN fit (scene variant and fit settings)."""
    # The pick-and-place runner fits its mapping in the trial (it has no mapping cache).
    if task["method"] != "nn" or task.get("runner") == "pick":
        return None
    key = {k: task[k] for k in ("scene", "trial", "seed", "trials", "fit_options")}
    return hashlib.sha1(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()


def fit_task(task: dict, cache_dir: str) -> str:
    """Fit (or find in the cache) the NN mapping of ``task``'s scene variant."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    scene = valve_scene.load_scene(task["scene"])
    # Trial k alone: its draw does not depend on the count (no list of every trial).
    tp = valve_trials.trial_at(task["trial"], task["seed"])
    fit_scene_mapping(
        task["config"], "nn", valve_trials.perturb_scene(scene, tp), cache_dir=Path(cache_dir)
    )
    return task["trial_id"]


def run_task(task: dict, out: str, cache_dir: str, _fitted=None) -> dict:
    """Run one trial into ``out/trials/<id>`` and return its row (status ``failed`` with the
    error's first line if it raised; the traceback is then in the folder)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ["DRAKE_TELEOP_CACHE"] = cache_dir
    started_at = time.time()
    t0 = time.perf_counter()
    folder = Path(out) / "trials" / f"{task['method']}-{task['trial']:03d}-{task['trial_id']}"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "traceback.txt").unlink(missing_ok=True)  # from an earlier failed attempt
    row = {
        "sweep": task["sweep"],
        "trial_id": task["trial_id"],
        "scene": task["scene"],
        "method": task["method"],
        "trial": task["trial"],
        "seed": None,
        "status": "ok",
        "error": "",
        **{f"grid.{k}": _cell(v) for k, v in task["point"].items()},
    }
    try:
        if task.get("runner") == "pick":
            row.update(_run_pick(task, folder))
            return _finished(row, t0, started_at)
        row["seed"] = valve_trials.trial_at(task["trial"], task["seed"]).seed
        config = copy.deepcopy(task["config"])
        config.output.out = str(folder)
        # The workers already fill the cores: each trial in one process.
        config.run.parallel_sides = False
        recorded = config.record.active
        if recorded:
            # The trial's own dataset holds its one episode: a dataset left by an attempt
            # that did not finish (a failed trial, a worker stopped mid-trial, which
            # cannot finalize it) is dropped rather than appended to.
            shutil.rmtree(folder / "dataset", ignore_errors=True)
        summary = run_experiment(config, trial_indices=[task["trial"]], progress=False)
        (record,) = summary["trials"]
        if record["status"] == "ok":
            metrics = summary["trial_metrics"][task["method"]][0]
            row.update(flatten(metrics))
            if recorded and metrics.get("episode_index") is not None:
                row["dataset"] = str((folder / "dataset").relative_to(out))
        else:  # the trial raised inside run_experiment (recorded there, traceback saved)
            row["status"] = "failed"
            row["error"] = record.get("error") or record["status"]
    except Exception as e:  # recorded, the sweep goes on
        row["status"] = "failed"
        row["error"] = f"{type(e).__name__}: {' '.join(str(e).split()) or '(no message)'}"
        (folder / "traceback.txt").write_text(traceback.format_exc())
    return _finished(row, t0, started_at)


def _finished(row: dict, t0: float, started_at: float) -> dict:
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = _worker_name()
    row["started_at"] = started_at
    row["finished_at"] = time.time()
    return row


#: Metrics of a pick-and-place trial kept in its row (the per-predicate verdicts stay in
#: its folder's ``summary.json``).
PICK_ROW_METRICS = (
    "success",
    "placement_error_m",
    "placement_error_deg",
    "duration_s",
    "operator_done",
    "interaction_force_n",
    "force_std_n",
)


def _run_pick(task: dict, folder: Path) -> dict:
    """One pick-and-place trial into ``folder`` (its ``summary.json``, the runner's);
    the row's status, error and metrics."""
    path = task_path(task["scene"])
    trial = pick_trials.TaskTrialParams(**task["pick"])
    summary = pick_trials.run_task_trials(
        load_task(path),
        [task["method"]],
        [trial],
        folder,
        base=path.parent,
        task_file=str(path),
        seed=task["seed"],
        progress=False,
    )
    (record,) = summary["trials"]
    out = {"seed": trial.seed}
    if record["status"] != "ok":
        # A trial that raised (its error in one line) or was stopped.
        return {**out, "status": "failed", "error": record.get("error") or record["status"]}
    metrics = summary["trial_metrics"][task["method"]][0]
    return {**out, **{k: metrics[k] for k in PICK_ROW_METRICS}}


def _overhead(rows: list[dict], received: dict[str, float]) -> float:
    """Mean engine time per trial: the idle gap before each trial on its worker (after
    the worker's first trial) plus the delivery of its row to the client."""
    by_worker: dict[str, list[dict]] = {}
    for r in rows:
        by_worker.setdefault(r["worker"], []).append(r)
    gaps = []
    for mine in by_worker.values():
        mine.sort(key=lambda r: r["started_at"])
        for prev, cur in zip(mine, mine[1:], strict=False):
            gaps.append(max(0.0, cur["started_at"] - prev["finished_at"]))
    delivery = [received[r["trial_id"]] - r["finished_at"] for r in rows]
    if not rows:
        return 0.0
    return (sum(gaps) + sum(delivery)) / len(rows)


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().name)
    except ValueError:  # not on a worker (run in-process)
        return "local"


def _cell(v):
    return json.dumps(v) if isinstance(v, list | dict) else v


def flatten(metrics: dict, prefix: str = "") -> dict:
    """A trial's metrics as flat columns: nested dicts as ``a.b``, lists as ``a.0``, ..."""
    out = {}
    for k, v in metrics.items():
        name = f"{prefix}{k}"
        if name in ("method",):
            continue
        if isinstance(v, dict):
            out.update(flatten(v, f"{name}."))
        elif isinstance(v, list | tuple):
            for i, x in enumerate(v):
                out[f"{name}.{i}"] = x
        else:
            out[name] = v
    return out


# ----------------------------------------------------------------------------------------
# Running


def run_sweep(
    spec: SweepSpec,
    out: Path,
    *,
    workers: int = 2,
    address: str | None = None,
    cache_dir: Path | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    record=None,
) -> dict:
    """Run (or resume) ``spec`` into ``out``; return what was done.

    With ``record`` (a :class:`~drake_teleop.recording.recording_config.RecordConfig`,
    active, without ``to``), each trial run now records its episode into its own folder's
    LeRobot dataset, ``trials/<trial>/dataset`` (its row's ``dataset`` column names it;
    none when the trial failed or was stopped). Trials finished before are not run again,
    so a resumed sweep records only the trials it runs.

    A trial whose row exists (``ok`` or ``failed``) is not run again, unless it failed
    and ``retry_failed`` is set (its row is then replaced).

    A stop request (:mod:`drake_teleop.common.interrupt`: SIGINT or SIGTERM inside
    ``graceful_signals``) is read every 0.1 s: the trials not finished are cancelled (the
    cluster's workers stop), the aggregate is written from the rows that exist and marked
    incomplete (``status.json``, ``aggregate.md``); the same command resumes.

    Returns:
        ``{"trials", "ran", "skipped", "failed", "failed_total", "wall_s", "startup_s",
        "task_wall_s", "overhead_per_trial_s", "workers", "stopped"}`` (``stopped``: the
        signal's name, or ``None``; ``failed`` of this run,
        ``failed_total`` in the results): ``startup_s`` is the cluster's start and the
        workers' imports; the engine overhead per trial is, per trial after a worker's
        first, the gap between the end of that worker's previous trial and the start of
        this one, plus the time from the trial's end to its row reaching the client.
    """
    # Dask is the sweep's alone; every other command starts without it.
    from distributed import as_completed
    from tqdm import tqdm

    out = Path(out)
    check_folder(out, spec)
    results = Results(out)
    tasks = expand(spec)
    if retry_failed:
        results.drop_failed()
    done = results.done()
    todo = [t for t in tasks if t["trial_id"] not in done]
    if record is not None and record.active:
        if record.to:
            # One dataset for every worker's trials would need one writer; each trial
            # writes its own instead.
            raise ValueError("a sweep records each trial into its own folder, not record.to")
        for task in todo:
            task["config"].record = copy.deepcopy(record)
    cache = str(Path(cache_dir) if cache_dir is not None else valve_fits.default_cache_dir())
    stats = {"trials": len(tasks), "ran": 0, "skipped": len(tasks) - len(todo), "failed": 0}
    t0 = time.perf_counter()
    task_wall = 0.0
    if todo:
        client, cluster = dask_client(workers, address)
        n_workers = len(client.scheduler_info()["workers"])
        received: dict[str, float] = {}
        ran: list[dict] = []
        try:
            # Imports once per worker, before the clock of the trials starts.
            client.run(warm_up)
            startup = time.perf_counter() - t0
            fits = {}
            futures = []
            for task in todo:
                if interrupt.requested():
                    break
                key = _fit_key(task)
                dep = None
                if key is not None and task["config"].output.use_cache:
                    if key not in fits:
                        fits[key] = client.submit(fit_task, task, cache, key=f"fit-{key[:16]}")
                    dep = fits[key]
                futures.append(
                    client.submit(
                        run_task, task, str(out), cache, dep, key=f"trial-{task['trial_id']}"
                    )
                )
            bar = tqdm(
                total=len(todo), desc=f"sweep {spec.name}", unit="trial", disable=not progress
            )
            # Polled rather than iterated, so that a stop request is read while every
            # worker is inside a trial (one takes about a minute).
            pending = as_completed(futures)
            while not pending.is_empty() and not interrupt.requested():
                batch = pending.next_batch(block=False)
                if not batch:
                    time.sleep(0.1)
                for future in batch:
                    row = future.result()
                    received[row["trial_id"]] = time.time()
                    ran.append(row)
                    results.add(row)
                    task_wall += row["wall_s"]
                    stats["ran"] += 1
                    stats["failed"] += row["status"] != "ok"
                    bar.set_postfix_str(f"done {stats['ran']}, failed {stats['failed']}")
                    bar.update(1)
            bar.close()
            if interrupt.requested():
                client.cancel(futures + list(fits.values()))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        n_workers, startup, ran, received = 0, 0.0, [], {}
    wall = time.perf_counter() - t0
    stats.update(
        stopped=interrupt.reason(),
        wall_s=wall,
        startup_s=startup,
        task_wall_s=task_wall,
        workers=n_workers,
        overhead_per_trial_s=_overhead(ran, received),
    )
    stats["failed_total"] = sum(r.get("status") != "ok" for r in results.rows)
    write_aggregate(out, spec, results, stopped=stats["stopped"], planned=len(tasks))
    return stats


__all__ = ["expand", "fit_task", "run_sweep", "run_task"]
