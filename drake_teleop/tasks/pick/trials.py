"""A run's trials of a pick-and-place task (any task other than the valve task's kind):
the runner of ``drake-teleop run TASK``.

:func:`run_task_trials` runs several trials per method
(:func:`~drake_teleop.tasks.pick.trial.run_task_trial`, the ideal scripted operator), each
with the variations :func:`sample_task_trials` draws from a seed (:func:`perturb_task`: the
objects' poses on both sides, the operator's stiffness and speed), records each as an
episode of a LeRobot dataset where asked (:mod:`drake_teleop.tasks.pick.record`), and writes
``summary.json`` (:func:`summarize_task`, :func:`format_task_table`). :func:`check_runnable`
and :func:`trials_plan` are what a command checks before it starts.
"""

import copy
import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_teleop.common import interrupt
from drake_teleop.common.errors import EXIT_USAGE, InputError
from drake_teleop.common.io import write_json_atomic
from drake_teleop.common.machine import machine_summary
from drake_teleop.common.plan import Plan
from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.recording.session import Recording
from drake_teleop.tasks.operator_plan import plan_goals
from drake_teleop.tasks.pick.record import episode_metadata, trial_extension
from drake_teleop.tasks.pick.trial import METHODS, run_task_trial
from drake_teleop.tasks.schema import load_task, task_path
from drake_teleop.tasks.schema.config import EVENT_SIDES, TaskConfig, TaskError

__all__ = [
    "LIMIT_SIMULATED_S",
    "METHODS",
    "TRIAL_STATUSES",
    "WALL_S_PER_SIMULATED_S",
    "TaskTrialParams",
    "check_runnable",
    "format_task_table",
    "perturb_task",
    "run_task_trials",
    "sample_task_trials",
    "summarize_task",
    "trials_plan",
]


@dataclass
class TaskTrialParams:
    """What one task trial varies, as a real study's repetitions would.

    Attributes:
        seed: the seed the trial was drawn from (its pose perturbations are drawn from it).
        position_noise_m: std of each perturbed object's shift in its parent's x-y plane.
        angle_noise_deg: std of each perturbed object's turn about its parent's z axis.
        operator_stiffness_scale: multiplies the scripted operator's hand stiffness.
        operator_speed_scale: multiplies the operator's speed (divides move durations).
    """

    seed: int = 0
    position_noise_m: float = 0.0
    angle_noise_deg: float = 0.0
    operator_stiffness_scale: float = 1.0
    operator_speed_scale: float = 1.0


def sample_task_trials(n: int, seed: int = 0) -> list[TaskTrialParams]:
    """``n`` trials drawn reproducibly from ``seed``; trial ``k`` is the same for any ``n``.

    Trial 0 is the nominal task (no perturbation, the operator as configured), so one
    trial reproduces the task file as written. The others move the objects a few
    millimetres and degrees in the plane they stand on (4 mm, 3 degrees std, both sides:
    a re-placed object, a re-calibrated camera; the mapping is fitted on the moved
    frames), and make the operator stiffer or softer (x0.8-1.25) and faster or slower
    (x0.8-1.2), the valve experiment's ranges
    (:func:`drake_teleop.tasks.valve.trials.sample_trials`).
    """
    if n < 1:
        raise ValueError(f"need at least one trial, got {n}")
    rng = np.random.default_rng(seed)
    out = [TaskTrialParams(seed=seed)]
    for _ in range(n - 1):
        out.append(
            TaskTrialParams(
                seed=int(rng.integers(2**31)),
                position_noise_m=0.004,
                angle_noise_deg=3.0,
                operator_stiffness_scale=float(rng.uniform(0.8, 1.25)),
                operator_speed_scale=float(rng.uniform(0.8, 1.2)),
            )
        )
    return out


def _perturbed(side) -> list:
    """The objects of a side that a trial moves: those standing on a root object (a table:
    an object without a parent) and free objects without a parent. Roots stay (moving a
    table moves all on it alike), and so do the parts of a fixture (a hole's walls ride on
    its plate: moved one by one, the hole would change)."""
    roots = {o.name for o in side.objects if not o.parent}
    return [o for o in side.objects if o.parent in roots or (not o.parent and o.kind == "free")]


def perturb_task(task: TaskConfig, trial: TaskTrialParams) -> TaskConfig:
    """A copy of ``task`` with its objects moved as ``trial`` says (:func:`_perturbed`'s
    objects of both sides, shifted in their parent's x-y plane and turned about its z axis:
    what stood on the table still stands; the frames on them move with them)."""
    out = copy.deepcopy(task)
    for e in out.events:  # the nominal plan's times: a faster operator meets them sooner
        e.time_s /= trial.operator_speed_scale
        e.duration_s /= trial.operator_speed_scale
    if trial.position_noise_m == 0 and trial.angle_noise_deg == 0:
        return out
    rng = np.random.default_rng(trial.seed)
    for side in EVENT_SIDES:
        for o in _perturbed(getattr(out, side)):
            dx, dy = rng.normal(0.0, trial.position_noise_m, 2)
            dyaw = rng.normal(0.0, trial.angle_noise_deg)
            xyz, rpy = list(o.pose.xyz), list(o.pose.rpy_deg)
            o.pose = PoseConfig(
                [float(xyz[0] + dx), float(xyz[1] + dy), float(xyz[2])],
                [float(rpy[0]), float(rpy[1]), float(rpy[2] + dyaw)],
            )
    return out


def check_runnable(task: TaskConfig) -> None:
    """Refuse what this runner cannot run (before anything is fitted or simulated).

    Raises:
        TaskError: events (servoed objects that move), or ``turned`` success checks (this
            runner does not log valve angles; valve tasks run through the valve runner).
    """
    if task.events:
        raise TaskError("events: the pick-and-place runner does not move servoed objects yet")
    for i, s in enumerate(task.success):
        if s.check == "turned":
            raise TaskError(
                f"success[{i}]: the pick-and-place runner does not judge turned valves "
                "(a valve task runs through the valve runner)"
            )


#: Wall seconds per simulated second of a pick-and-place trial on the 2-core development
#: machine (hydroelastic contact): 37.5 simulated s took 1 to 3 min.
WALL_S_PER_SIMULATED_S = 3.0
#: The most simulated seconds of trials one run plans without ``--no-limits`` (the valve
#: experiment's limit).
LIMIT_SIMULATED_S = 1e6
LIMIT_WHY = "about a month on one core; a larger study belongs on a cluster"


def trials_plan(task: TaskConfig, what: str, trials: int, base: Path | None = None) -> Plan:
    """The :class:`~drake_teleop.common.plan.Plan` of ``trials`` trials of ``task``: the
    nominal plan's simulated time (its moves' durations and holds) per trial."""
    goals = plan_goals(task, base=base)
    per_trial = sum(g.duration_s + g.hold_s for g in goals) + 1.0
    simulated = float(trials) * per_trial
    return Plan(
        what=f"{what} = {trials:,} trial(s) of ~{per_trial:.0f} simulated s",
        amount=simulated,
        unit="simulated s",
        limit=LIMIT_SIMULATED_S,
        why=LIMIT_WHY,
        wall_s=simulated * WALL_S_PER_SIMULATED_S,
        rate=f"at ~{WALL_S_PER_SIMULATED_S:g} wall s per simulated s, plus the fits",
    )


def _ms(values) -> dict:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return {"mean": None, "std": None, "max": None}
    return {"mean": float(v.mean()), "std": float(v.std()), "max": float(v.max())}


def summarize_task(method: str, rows: list[dict]) -> dict:
    """One method's ``summary.json`` entry from its finished trials' metrics.

    ``success_rate`` is the share of trials with every remote predicate met;
    ``duration_s`` mean and std across trials; ``interaction_force_n`` the mean over trials
    of each task's mean force, the mean of each task's std over time (``std``, as the
    valve summary's) and the spread of the per-trial means (``across_trials_std``);
    ``placement_error_m`` / ``placement_error_deg`` mean, std and max across trials of
    each trial's worst ``at_frame`` object (``None`` without one); ``failed_checks`` per
    failed trial the predicates it missed.
    """
    if not rows:
        raise ValueError(f"no trials to summarize for {method}")
    fm = [r["interaction_force_n"] for r in rows]
    return {
        "method": method,
        "trials": len(rows),
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "duration_s": _ms(r["duration_s"] for r in rows),
        "interaction_force_n": {
            "mean": float(np.mean(fm)),
            "std": float(np.mean([r["force_std_n"] for r in rows])),
            "across_trials_std": float(np.std(fm)),
        },
        "placement_error_m": _ms(r["placement_error_m"] for r in rows),
        "placement_error_deg": _ms(r["placement_error_deg"] for r in rows),
        "operator_done_rate": float(np.mean([r["operator_done"] for r in rows])),
        "failed_checks": [
            {
                "trial_index": r.get("trial_index"),
                "checks": [c for c in r["checks"] if not c["ok"]],
            }
            for r in rows
            if not r["success"]
        ],
        "wall_s": _ms(r["wall_s"] for r in rows),
    }


def format_task_table(summary: dict) -> str:
    """The Table II analog of a task run: per method success, duration, operator force
    and remote placement error (mean and worst over trials), as text."""
    header = (
        f"{'method':<10} {'success':>12} {'duration (s)':>15} {'operator force (N)':>19}  "
        "remote placement error (mean; worst)"
    )
    lines = [header]
    for m, s in summary["methods"].items():
        n = s["trials"]
        ok = round(s["success_rate"] * n)
        d, f = s["duration_s"], s["interaction_force_n"]
        e, a = s["placement_error_m"], s["placement_error_deg"]
        placed = (
            "-"
            if e["mean"] is None
            else f"{e['mean'] * 1e3:.1f} mm {a['mean']:.1f} deg; "
            f"{e['max'] * 1e3:.1f} mm {a['max']:.1f} deg"
        )
        rate = f"{ok}/{n} ({100 * s['success_rate']:.0f} %)"
        dur = f"{d['mean']:.2f} +- {d['std']:.2f}"
        force = f"{f['mean']:.2f} +- {f['std']:.2f}"
        lines.append(f"{m:<10} {rate:>12} {dur:>15} {force:>19}  {placed}")
    return "\n".join(lines)


#: How a trial ended, in ``summary.json``'s ``trials``.
TRIAL_STATUSES = ("ok", "failed", "interrupted", "not_run")


def _one_trial(
    task, method, k, tp, base, task_file, seed, recording, cache_dir=None
) -> dict | None:
    """Trial ``k`` of ``method`` (:func:`run_task_trial` on the perturbed task), recorded
    as an episode when there is a ``recording``."""
    trial_task = perturb_task(task, tp)
    extensions, fitted = [], []
    if recording is not None:
        extensions.append(trial_extension(recording, trial_task, method))
    try:
        r = run_task_trial(
            trial_task,
            method,
            base=base,
            speed_scale=tp.operator_speed_scale,
            stiffness_scale=tp.operator_stiffness_scale,
            extensions=extensions,
            on_fitted=fitted.append,
            cache_dir=cache_dir,
        )
    except BaseException:  # a trial that raised is no episode
        if recording is not None:
            recording.discard()
        raise
    if r is None:
        return None
    r["trial_index"] = k
    if recording is not None:
        # A trial stopped part-way is no episode.
        metadata = episode_metadata(
            trial_task,
            method,
            k,
            tp,
            r,
            record=recording.config,
            task_file=task_file,
            base=base,
            seed=seed,
        )
        r["episode_index"] = recording.end(metadata, keep=r["complete"], mapping=fitted[0])
    return r


def _print_trial(r: dict) -> None:
    err = r["placement_error_m"]
    placed = (
        "" if err is None else f", placement {err * 1e3:.1f} mm {r['placement_error_deg']:.1f} deg"
    )
    episode = "" if r.get("episode_index") is None else f", episode {r['episode_index']}"
    print(
        f"{r['method']} trial {r['trial_index']}: {'success' if r['success'] else 'failure'}, "
        f"{r['duration_s']:.2f} s{placed} ({r['wall_s']:.0f} s wall){episode}",
        flush=True,
    )


def run_task_trials(
    task: TaskConfig,
    methods: list[str],
    trial_params: list[TaskTrialParams],
    out: Path,
    *,
    base: Path | None = None,
    task_file: str | None = None,
    seed: int | None = None,
    progress: bool = True,
    recording: Recording | None = None,
    cache_dir=None,
) -> dict:
    """Each trial of ``trial_params`` with each of ``methods`` (trial ``k`` is the same
    task for every method), and ``summary.json`` in ``out``.

    A trial that raises is recorded (status ``failed``, its error in one line) and the
    others go on. A stop request ends the running trial (``interrupted``, its metrics so
    far in ``partial_metrics``); the rest are ``not_run`` and the summary says
    ``"complete": false``.

    With a ``recording`` (:func:`~drake_teleop.tasks.pick.record.make_recording`) each
    finished trial is an episode of its dataset (its metadata:
    :func:`~drake_teleop.tasks.pick.record.episode_metadata`; its fitted mapping beside
    it), the episode's index in the trial's metrics; a trial that raised or was stopped
    is none. The dataset is finalized however the run ends. ``cache_dir``: the NN
    mapping cache (:func:`~drake_teleop.tasks.pick.trial.fit_task_mapping`; ``False``:
    none).

    Returns:
        The summary as written: ``task``, ``task_file``, ``runner``, ``complete``,
        ``trial_counts``, ``seed`` (the one the trials were drawn from, as given),
        ``trials_per_method``, ``methods`` (:func:`summarize_task` of each method with a
        finished trial), ``trial_metrics``,
        ``trials`` (one record per method and trial: parameters, status), ``machine``,
        ``total_wall_s``.
    """
    check_runnable(task)
    out = Path(out)
    t_start = time.perf_counter()
    per_method: dict[str, list[dict]] = {m: [] for m in methods}
    records: list[dict] = []
    try:
        for method in methods:
            for k, tp in enumerate(trial_params):
                record = {"method": method, "trial_index": k, "trial": dataclasses.asdict(tp)}
                records.append(record)
                if interrupt.requested():
                    record["status"] = "not_run"
                    continue
                try:
                    r = _one_trial(task, method, k, tp, base, task_file, seed, recording, cache_dir)
                except Exception as e:  # one trial's failure must not end the run
                    record.update(
                        status="failed", error=f"{type(e).__name__}: {' '.join(str(e).split())}"
                    )
                    if progress:
                        print(f"{method} trial {k}: failed: {record['error']}", flush=True)
                    continue
                if r is None:  # stopped while fitting
                    record["status"] = "interrupted"
                    continue
                if not r["complete"]:
                    record.update(status="interrupted", partial_metrics=r)
                    continue
                record["status"] = "ok"
                per_method[method].append(r)
                if progress:
                    _print_trial(r)
    finally:
        # However the loop ends, the dataset is finalized (LeRobot writes its parquet
        # footers here): it loads with every episode saved so far.
        if recording is not None:
            recording.close()
    counts = {s: sum(r["status"] == s for r in records) for s in TRIAL_STATUSES}
    summary = {
        "task": task.name,
        "task_file": task_file,
        "runner": "pick-and-place",
        "operator": "ideal",
        "complete": counts["ok"] + counts["failed"] == len(records),
        "trial_counts": counts,
        "seed": seed,
        "trials_per_method": len(trial_params),
        "methods": {m: summarize_task(m, per_method[m]) for m in methods if per_method[m]},
        "trial_metrics": per_method,
        "trials": records,
        "machine": machine_summary("one process"),
        "total_wall_s": time.perf_counter() - t_start,
    }
    write_json_atomic(out / "summary.json", summary)
    return summary


def main(argv=None) -> int:
    """``python -m drake_teleop.tasks.pick.trials TASK [--method M ...]``: one trial per
    method, nominal, printed as a table (``drake-teleop run TASK`` runs trials with
    variations and writes a summary)."""
    import argparse
    import json
    import sys

    ap = argparse.ArgumentParser(prog="python -m drake_teleop.tasks.pick.trials")
    ap.add_argument("task", help="a task file (or a shipped task's name)")
    ap.add_argument("--method", choices=[*METHODS, "all"], default="all")
    ap.add_argument("--json", action="store_true", help="print each trial's metrics as JSON")
    args = ap.parse_args(argv)
    try:
        path = task_path(args.task)
        task = load_task(path)
        methods = list(METHODS) if args.method == "all" else [args.method]
        rows = [run_task_trial(task, m, base=path.parent) for m in methods]
    except InputError as e:
        print(f"pick.trials: {e}", file=sys.stderr)
        return EXIT_USAGE
    print(f"task {task.name!r}, 1 trial per method, ideal scripted operator")
    print(f"{'method':<10} {'success':>7} {'duration s':>10} {'force N':>8} {'placement':>14}")
    for r in rows:
        err = r["placement_error_m"]
        placed = "-" if err is None else f"{err * 1000:.1f} mm {r['placement_error_deg']:.1f} deg"
        print(
            f"{r['method']:<10} {str(r['success']):>7} {r['duration_s']:>10.2f} "
            f"{r['interaction_force_n']:>8.2f} {placed:>14}"
        )
        if args.json:
            print(json.dumps(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
