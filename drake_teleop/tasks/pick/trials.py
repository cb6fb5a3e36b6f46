"""Trials of a task whose objects are primitives or model files (pick-and-place), with
the ideal scripted operator: the runner of tasks other than the valve task.

:func:`run_task_trial` fits the mapping on the task's frames (:func:`fit_task_mapping`),
builds the bilateral diagram with the task's objects in both worlds
(:class:`~drake_teleop.tasks.schema.plant.TaskObjectsExtension`; the direct baseline's
local world has none: its operator aims at the remote objects through the base transform,
as in the valve experiment), drives the local robot through the plan's sub-goals
(:func:`~drake_teleop.tasks.operator_plan.plan_goals`) and judges the success predicates
on the remote side at the end (:func:`~drake_teleop.tasks.schema.success.evaluate_success`).
:func:`run_task_trials` runs several trials per method, each with the variations
:func:`sample_task_trials` draws from a seed (:func:`perturb_task`: the objects' poses on
both sides, the operator's stiffness and speed), and writes ``summary.json``
(:func:`summarize_task`, :func:`format_task_table`); ``drake-teleop run`` is its command.

Not yet: servoed objects (events), the camera operator and the NN cache.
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
from drake_teleop.mappings import DirectMapping, FlowMapping, IterativeMapping
from drake_teleop.robots.panda import GripperConfig
from drake_teleop.tasks.operator_plan import plan_goals
from drake_teleop.tasks.schema import load_task, task_path
from drake_teleop.tasks.schema.config import EVENT_SIDES, TaskConfig, TaskError
from drake_teleop.tasks.schema.geometry import fit_poses
from drake_teleop.tasks.schema.plant import TaskObjectsExtension
from drake_teleop.tasks.schema.success import evaluate_success
from drake_teleop.tasks.valve.fits import ITERATIVE_SETTINGS, NN_SETTINGS
from drake_teleop.tasks.valve.script import to_waypoints
from drake_teleop.tasks.valve.trial_setup import (
    GRIPPER_KD,
    GRIPPER_KP,
    remote_start_configuration,
)
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.handles import logs_to_dict
from drake_teleop.world.world import ee_pose
from drake_teleop.world.world_config import SideConfig

__all__ = [
    "METHODS",
    "TaskTrialParams",
    "check_runnable",
    "fit_task_mapping",
    "format_task_table",
    "perturb_task",
    "run_task_trial",
    "run_task_trials",
    "sample_task_trials",
    "summarize_task",
    "task_bilateral_config",
    "trials_plan",
]

#: The mapping methods a task trial runs.
METHODS = ("iterative", "nn", "direct")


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


def fit_task_mapping(task: TaskConfig, method: str, base: Path | None = None):
    """The local -> remote mapping of ``method``: fitted on the task's frames and via steps
    (:func:`~drake_teleop.tasks.schema.geometry.fit_poses`) with the valve experiment's
    settings, or the fixed transform between the robot bases (``direct``)."""
    if method == "direct":
        X = task.remote.base.transform().multiply(task.local.base.transform().inverse())
        return DirectMapping(X.rotation().ToQuaternion().wxyz(), X.translation())
    local, remote = fit_poses(task, base)
    if method == "iterative":
        return IterativeMapping.fit(local, remote, **ITERATIVE_SETTINGS)
    if method == "nn":
        # A stop request (Ctrl-C) ends training early (an unconverged mapping).
        return FlowMapping.fit(local, remote, callback=interrupt.raise_if_requested, **NN_SETTINGS)
    raise ValueError(f"unknown method {method!r}; choose from {METHODS}")


class _Objects(TaskObjectsExtension):
    """The task's objects on the sides listed (the direct baseline: the remote one)."""

    def __init__(self, task, base, sides):
        super().__init__(task, base)
        self.sides = sides

    def add_to_plant(self, side: str, plant, side_config) -> None:
        if side in self.sides:
            super().add_to_plant(side, plant, side_config)


def task_bilateral_config(task: TaskConfig, mapping, stiffness_scale: float = 1.0):
    """The bilateral config of a task trial: the Panda on each side at the task's base, the
    paper's gains (the local robot's scaled by 0.1), the valve experiment's gripper gains,
    the operator's hand stiffness times ``stiffness_scale`` (its damping times the square
    root); the remote robot starts at the mapped local start pose. Returns
    ``(config, X_WE0)``, ``X_WE0`` the local end effector's start (and home) pose."""

    def side(name: str, gain_scale: float) -> SideConfig:
        b = getattr(task, name).base
        return SideConfig(
            base=PoseConfig(list(b.xyz), list(b.rpy_deg)),
            gain_scale=gain_scale,
            gripper=GripperConfig(kp=GRIPPER_KP, kd=GRIPPER_KD),
        )

    config = BilateralTeleopConfig(
        local=side("local", 0.1), remote=side("remote", 1.0), log_period=0.01
    )
    config.reference_log_period = config.log_period
    # Pinches are patches (the objects and the finger pads are compliant hydroelastic):
    # point contact lets a held object turn freely about the pinch axis.
    config.contact_model = "hydroelastic_with_fallback"
    op = config.operator
    op.stiffness *= stiffness_scale
    op.rot_stiffness *= stiffness_scale
    # Damping follows stiffness as sqrt, keeping the hand's damping ratio (as in valve trials).
    op.damping *= np.sqrt(stiffness_scale)
    op.rot_damping *= np.sqrt(stiffness_scale)
    X_WE0 = ee_pose(config.local)
    config.remote.q0 = remote_start_configuration(config, mapping, X_WE0).tolist()
    return config, X_WE0


def run_task_trial(
    task: TaskConfig,
    method: str,
    *,
    base: Path | None = None,
    speed_scale: float = 1.0,
    stiffness_scale: float = 1.0,
    progress=None,
) -> dict | None:
    """One trial of ``task`` with ``method`` and the ideal scripted operator.

    A stop request (:mod:`drake_teleop.common.interrupt`: SIGINT/SIGTERM inside
    ``graceful_signals``) ends the simulation at the next step (the simulator's monitor)
    and the trial returns its metrics so far with ``complete`` false.

    Args:
        base: the folder the task's model files' paths start from (its file's folder).
        speed_scale: > 1 is a faster operator.
        stiffness_scale: multiplies the operator's hand stiffness.
        progress: ``callable(t, t_max)`` called as the simulation advances.

    Returns:
        JSON-ready metrics: ``success`` (every predicate on the remote side),
        ``checks`` (each one's verdict and values, :func:`evaluate_success`),
        ``placement_error_m`` / ``placement_error_deg`` (the largest ``at_frame`` distance
        and angle on the remote side; ``None`` without one), ``duration_s`` (until the
        operator's plan ended), ``interaction_force_n`` (mean norm of the operator's
        force on the local end effector; ``force_std_n`` its std over the task),
        ``local_checks``, ``complete``, ``wall_s``. ``None`` if a stop request came during
        the fit.

    Raises:
        TaskError: events (servoed objects move: not run yet), or a model Drake refuses.
    """
    if task.events:
        raise TaskError("events: a task trial does not move servoed objects yet")
    wall0 = time.perf_counter()
    mapping = fit_task_mapping(task, method, base)
    if interrupt.requested():
        return None
    config, X_WE0 = task_bilateral_config(task, mapping, stiffness_scale)
    goals = plan_goals(task, method=method, speed_scale=speed_scale, home_X_WE=X_WE0, base=base)
    script = to_waypoints(goals)
    t_max = sum(w.duration_s + w.timeout_s for w in script) + 1.0
    sides = ("remote",) if method == "direct" else EVENT_SIDES
    objects = _Objects(task, base, sides)
    handles = MakeBilateralTeleopDiagram(config, mapping, script=script, extensions=[objects])
    sim = handles.create_simulator()
    ctx = sim.get_mutable_context()
    op = handles.operator
    op_ctx = op.GetMyContextFromRoot(ctx)
    while not op.is_done(op_ctx) and ctx.get_time() < t_max - 1e-9:
        sim.AdvanceTo(min(ctx.get_time() + 0.25, t_max))
        if interrupt.requested():  # the monitor ended AdvanceTo
            break
        if progress is not None:
            progress(ctx.get_time(), t_max)
    t_done = ctx.get_time()
    complete = not interrupt.requested()
    if complete:
        sim.AdvanceTo(t_done + 0.5)  # the objects at rest after the release

    def poses(side: str) -> dict:
        plant_ctx = handles.plants[side].GetMyContextFromRoot(ctx)
        return {n: f.CalcPoseInWorld(plant_ctx) for n, f in objects.added[side].frames.items()}

    def judged(side: str) -> list[dict]:
        t = copy.deepcopy(task)
        for s in t.success:
            s.side = side
        return evaluate_success(t, {side: poses(side)}, base=base)

    checks = judged("remote")
    placed = [c for c in checks if c["check"] == "at_frame"]
    logs = logs_to_dict(handles, ctx)
    t = logs["operator_wrench_t"]
    force = np.linalg.norm(logs["operator_wrench"][t <= t_done + 1e-9, 3:], axis=1)
    return {
        "method": method,
        "success": bool(all(c["ok"] for c in checks)),
        "checks": checks,
        "placement_error_m": max((c["distance_m"] for c in placed), default=None),
        "placement_error_deg": max((c["angle_deg"] for c in placed), default=None),
        "duration_s": float(t_done),
        "operator_done": bool(op.is_done(op_ctx)),
        "interaction_force_n": float(force.mean()),
        "force_std_n": float(force.std()),
        "local_checks": judged("local") if method != "direct" else None,
        "complete": complete,
        "wall_s": time.perf_counter() - wall0,
    }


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
) -> dict:
    """Each trial of ``trial_params`` with each of ``methods`` (trial ``k`` is the same
    task for every method), and ``summary.json`` in ``out``.

    A trial that raises is recorded (status ``failed``, its error in one line) and the
    others go on. A stop request ends the running trial (``interrupted``, its metrics so
    far in ``partial_metrics``); the rest are ``not_run`` and the summary says
    ``"complete": false``.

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
    for method in methods:
        for k, tp in enumerate(trial_params):
            record = {"method": method, "trial_index": k, "trial": dataclasses.asdict(tp)}
            records.append(record)
            if interrupt.requested():
                record["status"] = "not_run"
                continue
            try:
                r = run_task_trial(
                    perturb_task(task, tp),
                    method,
                    base=base,
                    speed_scale=tp.operator_speed_scale,
                    stiffness_scale=tp.operator_stiffness_scale,
                )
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
            r["trial_index"] = k
            if not r["complete"]:
                record.update(status="interrupted", partial_metrics=r)
                continue
            record["status"] = "ok"
            per_method[method].append(r)
            if progress:
                err = r["placement_error_m"]
                placed = (
                    ""
                    if err is None
                    else f", placement {err * 1e3:.1f} mm {r['placement_error_deg']:.1f} deg"
                )
                print(
                    f"{method} trial {k}: {'success' if r['success'] else 'failure'}, "
                    f"{r['duration_s']:.2f} s{placed} ({r['wall_s']:.0f} s wall)",
                    flush=True,
                )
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
    """``python -m drake_teleop.tasks.pick_trial TASK [--method M ...]``: one trial per
    method, nominal, printed as a table (``drake-teleop run TASK`` runs trials with
    variations and writes a summary)."""
    import argparse
    import json
    import sys

    ap = argparse.ArgumentParser(prog="python -m drake_teleop.tasks.pick_trial")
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
        print(f"pick_trial: {e}", file=sys.stderr)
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
