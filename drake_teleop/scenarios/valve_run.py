"""One trial of the valve experiment: the bilateral diagram with valves, simulated.

:func:`run_trial` builds the trial's diagram from what
:mod:`~drake_teleop.scenarios.valve_setup` makes (:func:`make_config`'s bilateral config,
a :class:`ReplayExtension` when drawing in Meshcat), drives the local robot with the
scripted operator's closed-loop valve-turning plan, simulates until the operator is done,
and returns the trial's metrics and arrays (:mod:`~drake_teleop.scenarios.valve_arrays`).
:func:`~drake_teleop.scenarios.valve_experiment.run_experiment` runs methods x trials.

The names of :mod:`~drake_teleop.scenarios.valve_setup` and
:mod:`~drake_teleop.scenarios.valve_arrays` listed in ``__all__`` are importable from here
too.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from drake_teleop import interrupt
from drake_teleop.io import write_text_atomic
from drake_teleop.scenarios import valve_mappings, valve_scene, valve_script, valve_trials
from drake_teleop.scenarios.online_refit import swap_steps
from drake_teleop.scenarios.valve_arrays import (
    fit_summary,
    force_by_phase,
    reference_steps,
    stretch_along_path,
    trial_arrays,
)
from drake_teleop.scenarios.valve_metrics import trial_metrics
from drake_teleop.scenarios.valve_run_config import ValveRunOptions
from drake_teleop.scenarios.valve_setup import (
    BLOCK_NAME,
    ReplayExtension,
    camera_operator_factory,
    check_replay_paths,
    has_local_valves,
    make_config,
    remote_start_configuration,
)

__all__ = [
    "BLOCK_NAME",
    "ReplayExtension",
    "force_by_phase",
    "has_local_valves",
    "make_config",
    "remote_start_configuration",
    "run_trial",
    "trial_arrays",
]


def run_trial(
    scene: valve_scene.ValveSceneConfig,
    method: str,
    trial: valve_trials.TrialParams,
    *,
    mapping=None,
    fit_info: dict | None = None,
    valves: list[int] | None = None,
    operator: valve_script.TaskScriptConfig | None = None,
    meshcat=None,
    t_max: float | None = None,
    progress=None,
    use_cache: bool = True,
    replay_html: Path | None = None,
    interfaces=None,
    robots: dict | None = None,
    channel=None,
    feedback=None,
    safety=None,
    config_hook=None,
    options: ValveRunOptions | None = None,
):
    """One trial of one method.

    Args:
        scene: the nominal scene (the trial perturbs it).
        method: ``"iterative"``, ``"nn"`` or ``"direct"``.
        trial: what this trial varies.
        mapping: a mapping fitted on the perturbed scene (fitted here if None).
        fit_info: what the fit reported, stored with the metrics.
        valves: which valves to turn (default all).
        operator: the operator's timings (default :class:`valve.OperatorConfig`).
        meshcat: a ``Meshcat`` to draw both worlds in (and record a replay).
        t_max: simulated-time cap (default: the script's total with all time-outs).
        progress: ``callable(sim_time_s, t_max)`` called as the simulation advances.
        use_cache: read/write the NN mapping cache.
        replay_html: with ``meshcat``, write the self-contained HTML replay here.
        interfaces: a :class:`~drake_teleop.hardware.options.RobotInterfaces` (robots
            over LCM); default both simulated.
        robots: ``{"local": RobotConfig, "remote": RobotConfig}`` (either may be left
            out: the Panda); the scene is checked against their workspaces first.
        channel, feedback, safety: the link layer's configs
            (:mod:`~drake_teleop.scenarios.link_config`; default: ideal channel, ``auto``
            feedback, the default limits).
        config_hook: ``callable(config)`` that edits the trial's
            ``BilateralTeleopConfig`` before the diagram is built (e.g. another remote
            start).
        options: reference rate and latency, the local controller's damping and posture
            spring, and the operator (``"ideal"`` or ``"camera"``; the camera operator's
            plan has no via-points); default the standard run.

    Returns:
        ``(metrics, arrays, logs)``: JSON-ready metrics, the arrays of
        :func:`trial_arrays`, and the raw ``logs_to_dict`` output.
    """
    from drake_teleop.scenarios.bilateral import MakeBilateralTeleopDiagram

    if method not in valve_mappings.METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {valve_mappings.METHODS}")
    if robots:
        valve_scene.check_scene(scene, robots)
    sc = valve_trials.perturb_scene(scene, trial)
    if mapping is None:
        t0 = time.perf_counter()
        mapping, fit_info = valve_mappings.fit_mapping(
            method, sc, cache_dir=None if use_cache else False
        )
        fit_info = {**fit_info, "fit_wall_s": time.perf_counter() - t0}
    animation, extensions = None, []
    if meshcat is not None:
        from pydrake.geometry import MeshcatAnimation

        animation = MeshcatAnimation(frames_per_second=25)
        extensions.append(ReplayExtension(animation))
    opts = ValveRunOptions() if options is None else options
    config, X_WE0 = make_config(sc, method, mapping, trial, robots=robots, options=opts)
    camera = opts.operator == "camera"
    if camera and interfaces is not None and interfaces.any_lcm:
        raise ValueError("the camera operator drives simulated robots only")
    if camera and sc.events:
        raise ValueError("the camera operator does not follow moving blocks (scene events)")
    for name, value in (("channel", channel), ("feedback", feedback), ("safety", safety)):
        if value is not None:
            setattr(config, name, value)
    if config_hook is not None:
        config_hook(config)
    watched = "remote" if (camera and not has_local_valves(method)) else "local"

    def plan(targets):
        return valve_script.task_script(
            targets,
            sc,
            operator=operator,
            speed_scale=trial.operator_speed_scale,
            valves=valves,
            home_X_WE=X_WE0,
            # The camera operator's plan has no via-points.
            via_points=None if camera else valve_script.operator_via_points(method, sc),
        )

    if camera:  # it aims at the grasps of the side it watches
        goals = plan(valve_scene.grasp_transforms(sc, watched))
    else:
        goals = plan(valve_script.operator_targets(method, sc))
    if sc.events and not camera:
        # Blocks move: the operator aims at each valve where it is when the plan is done
        # with it (nominal times; the moves happen in free space before a valve), the
        # direct one at the moved remote valves.
        times = valve_script.valve_end_times(goals, len(sc.local.valves))
        goals = plan(valve_script.operator_targets(method, sc, times))
    script = valve_script.to_waypoints(goals)
    if t_max is None:
        t_max = sum(w.duration_s + w.timeout_s for w in script) + 1.0
    make_operator = None
    if camera:
        make_operator = camera_operator_factory(sc, goals, watched, trial, opts)
        # Corrections and re-grasps take time the scripted plan does not budget.
        t_max = 3.0 * t_max
    robot_kwargs = {} if interfaces is None else interfaces.apply(config)
    refit = None
    if sc.events and method != "direct":
        refit = valve_mappings.online_refit(method, sc, mapping)

    def build(half=None):
        return MakeBilateralTeleopDiagram(
            config,
            mapping,
            script=None if camera else script,
            meshcat=meshcat,
            extensions=extensions,
            refit=refit,
            make_operator=make_operator,
            half=half,
            **robot_kwargs,
        )

    split = None
    if opts.parallel_sides:
        # Each side in its own process, in lockstep at the reference samples: the same
        # floats in less wall time on two free cores (scenarios.bilateral_split).
        from drake_teleop.scenarios.bilateral_split_run import ParallelSides

        split = ParallelSides(build)
        handles, sim = split.handles, split.simulator
        advance = split.advance_to
    else:
        handles = build()
        # Its monitor ends AdvanceTo at the next step on a Ctrl-C (drake_teleop.interrupt).
        sim = handles.create_simulator()
        advance = sim.AdvanceTo
    run = _Run(
        sc, method, trial, mapping, fit_info, valves, goals, t_max, progress, camera, watched,
        refit, config, animation, extensions, meshcat, replay_html,
    )  # fmt: skip
    try:
        return _simulate(run, handles, sim, advance, split)
    finally:
        if split is not None:
            split.close()


@dataclasses.dataclass
class _Run:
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


def _simulate(run: _Run, handles, sim, advance, split):
    """Simulates a built trial until the operator is done; its metrics, arrays and logs.

    Args:
        advance: ``advance(t)`` advances the simulation (``sim.AdvanceTo``, or the split
            run's :meth:`ParallelSides.advance_to`).
        split: the :class:`ParallelSides` of a split run, or ``None``.
    """
    from drake_teleop.scenarios.bilateral import logs_to_dict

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
        from drake_teleop.scenarios.bilateral_split import merge_link_stats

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
    faults = {
        side: guard.longest_fault_s(guard.GetMyContextFromRoot(ctx))
        for side, guard in handles.link.mapping_guards.items()
    }
    faults.update(remote_faults or {})
    for side in ("remote", "local"):  # the whole diagram's order of its guards
        longest = faults.get(side, 0.0)
        if longest > limit + 1e-9:
            return (
                f"the mapping to the {side} side was faulty (raised or non-finite) for "
                f"{longest:.2f} s > {limit} s"
            )
    return None
