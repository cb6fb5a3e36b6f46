"""A built valve trial simulated: until the operator is done, then its metrics.

:func:`~drake_teleop.tasks.valve.trial.run_trial` prepares the trial (scene, config,
operator's plan, the diagram or its two halves) and hands it to :func:`simulate`, which
advances it, gathers the logs (both halves' for a split run) and computes the trial's
metrics and arrays.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from drake_teleop.common import interrupt
from drake_teleop.common.io import write_text_atomic
from drake_teleop.refit.online_refit import swap_steps
from drake_teleop.tasks.valve.arrays import (
    fit_summary,
    force_by_phase,
    reference_steps,
    stretch_along_path,
    trial_arrays,
)
from drake_teleop.tasks.valve.metrics import trial_metrics
from drake_teleop.tasks.valve.trial_setup import check_replay_paths
from drake_teleop.teleop.handles import logs_to_dict
from drake_teleop.teleop.split import merge_link_stats

__all__ = ["TrialRun", "simulate"]


@dataclasses.dataclass
class TrialRun:
    """What :func:`run_trial` prepared for the simulation (its arguments' names)."""

    sc: object
    method: str
    trial: object
    mapping: object
    fit_info: dict
    valves: list | None
    goals: list
    t_max: float
    progress: object
    camera: bool
    watched: str
    refit: object
    config: object
    animation: object
    extensions: list
    meshcat: object
    replay_html: Path | None


def simulate(run: TrialRun, handles, sim, advance, split):
    """Simulates a built trial until the operator is done; its metrics, arrays and logs.

    Args:
        advance: ``advance(t)`` advances the simulation (``sim.AdvanceTo``, or the split
            run's :meth:`ParallelSides.advance_to`).
        split: the :class:`ParallelSides` of a split run, or ``None``.
    """

    sc, method, trial, mapping, fit_info = run.sc, run.method, run.trial, run.mapping, run.fit_info
    valves, goals, t_max, progress, camera = (
        run.valves,
        run.goals,
        run.t_max,
        run.progress,
        run.camera,
    )
    watched, refit, config, meshcat = run.watched, run.refit, run.config, run.meshcat
    ctx = sim.get_mutable_context()
    op = handles.operator
    op_ctx = op.GetMyContextFromRoot(ctx)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    chunk = 0.25
    failure = None
    while not op.is_done(op_ctx) and ctx.get_time() < t_max - 1e-9 and not interrupt.requested():
        advance(min(ctx.get_time() + chunk, t_max))
        handles.check_interfaces(ctx)  # a robot over LCM that stopped ends the trial
        if progress is not None:
            progress(ctx.get_time(), t_max)
        failure = _link_failure(handles, ctx, None if split is None else split.remote_guard_faults)
        if failure is not None:
            break
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    t_done = ctx.get_time()
    stopped = interrupt.requested()
    if not stopped:
        # Half a second more, so the logs show the valves at rest after the release.
        advance(t_done + 0.5)
    if refit is not None:  # end the re-fit worker process (after an exception: at exit)
        handles.systems["mapping_updater"].close()
    if run.animation is not None:
        recorder = run.extensions[0].recorder
        check_replay_paths(meshcat, recorder, recorder.GetMyContextFromRoot(ctx))
        meshcat.SetAnimation(run.animation)
        if run.replay_html is not None:
            write_text_atomic(run.replay_html, meshcat.StaticHtml())
    logs = logs_to_dict(handles, ctx)
    limits = {side: c.torque_limits for side, c in handles.controllers.items()}
    link = handles.link.stats(ctx) if handles.link.channels else {}
    fwd = handles.forward_mapping.eval_stats(handles.forward_mapping.GetMyContextFromRoot(ctx))
    if split is None:
        bwd = handles.backward_mapping.eval_stats(
            handles.backward_mapping.GetMyContextFromRoot(ctx)
        )
    else:
        # The remote half's logs, link and mapping (its world, its receivers).

        remote = split.remote_report()
        logs = _merge_logs(logs, remote["logs"])
        limits.update(remote["torque_limits"])
        link = merge_link_stats(link, remote["link"])
        bwd = remote["mapping_eval"]
    arrays = trial_arrays(logs, sc, method, limits)
    metrics = trial_metrics(arrays, t_end=t_done, valves=valves)
    metrics["force_by_phase_n"] = force_by_phase(arrays, goals, t_done)
    if camera:
        metrics["camera"] = {
            "watched": watched,
            "corrections": op.corrections(op_ctx),
            "regrasps": op.regrasps(op_ctx),
            "looks": op.looks(op_ctx),
        }
    calls = fwd.eval_count + bwd.eval_count
    metrics.update(
        {
            "method": method,
            "trial": dataclasses.asdict(trial),
            "done": bool(op.is_done(op_ctx)) and failure is None,
            # False: a stop request (Ctrl-C) ended the simulation early; the logs end there.
            "complete": not stopped,
            "failure": failure,
            **link,
            "timeouts": op.timeouts(op_ctx),
            "mapping_eval_ms": (
                1e3 * (fwd.total_eval_time_s + bwd.total_eval_time_s) / calls
                if calls
                else float("nan")
            ),
            "mapping_calls": calls,
            "sim_time_s": t_done,
            "wall_time_s": wall,
            "real_time_factor": t_done / wall,
            # On a shared machine the process gets less than a core; simulated time per
            # CPU second is what a quiet machine would give (the loop is single-threaded;
            # with parallel sides this process's CPU time only, its polling waits included).
            "cpu_time_s": cpu,
            "cpu_real_time_factor": t_done / cpu,
            "fit": fit_summary(mapping, fit_info),
            **stretch_along_path(mapping, arrays["p_local"]),
        }
    )
    if split is not None:
        # How unequal the halves are: each process's time waiting for the other.
        metrics["parallel_sides"] = {
            "local_wait_s": split.wait_s,
            "remote_wait_s": remote["wait_s"],
        }
    if refit is not None:
        upd = handles.systems["mapping_updater"]
        upd_ctx = upd.GetMyContextFromRoot(ctx)
        refits = upd.refits(upd_ctx)
        steps = reference_steps(logs, refits, refit.updater.blend_s)
        steps.update(
            swap_steps(
                upd.swaps(upd_ctx),
                refit.updater.blend_s,
                logs["local_ee_pose_t"],
                logs["local_ee_pose"],
                update_period_s=config.reference_period,
            )
        )
        metrics.update(
            {
                **steps,
                "refits": len(refits),
                # Held at pre-grasp poses while the updater was busy (our operator model).
                "operator_wait_s": op.wait_s(op_ctx) if refit.operator_waits else 0.0,
                "refits_superseded": len(upd.superseded(upd_ctx)),
                "refit_worker": refit.updater.worker,
                "refit_t_request_s": [r["t_request"] for r in refits],
                "refit_t_available_s": [r["t_available"] for r in refits],
                "refit_latency_ms": [r["latency_ms"] for r in refits],
                "refit_fit_wall_ms": [r["fit_wall_ms"] for r in refits],
                "refit_wait_wall_ms": [r["wait_wall_ms"] for r in refits],
                "refit_converged": [r["converged"] for r in refits],
                "refit_steps": [r["steps"] for r in refits],
                "estimator": refit.estimator.to_dict(),
                "updater": dataclasses.asdict(refit.updater),
            }
        )
    return metrics, arrays, logs


def _merge_logs(local: dict, remote: dict) -> dict:
    """A half's logs with the other's, in the whole diagram's order (local, remote, the
    operator's)."""
    first = {k: v for k, v in local.items() if k.startswith("local_")}
    rest = {k: v for k, v in local.items() if not k.startswith("local_")}
    return {**first, **remote, **rest}


def _link_failure(handles, ctx, remote_faults=None) -> str | None:
    """Why the trial must stop (the mapping faulty for too long), or ``None``.

    ``remote_faults``: the remote half's guards' longest faults by side (a split run).
    """
    limit = handles.config.safety.mapping_fault_limit_s
    faults = {**handles.link.longest_faults(ctx), **(remote_faults or {})}
    for side in ("remote", "local"):  # the whole diagram's order of its guards
        longest = faults.get(side, 0.0)
        if longest > limit + 1e-9:
            return (
                f"the mapping to the {side} side was faulty (raised or non-finite) for "
                f"{longest:.2f} s > {limit} s"
            )
    return None
