"""One trial of the valve experiment: the bilateral diagram with valves, simulated.

:func:`run_trial` builds the trial's diagram from what
:mod:`~drake_teleop.tasks.valve.trial_setup` makes (:func:`make_config`'s bilateral config,
a :class:`ReplayExtension` when drawing in Meshcat), drives the local robot with the
scripted operator's closed-loop valve-turning plan, simulates until the operator is done
(:mod:`~drake_teleop.tasks.valve.trial_sim`; the two sides in two processes with
``parallel_sides``), and returns the trial's metrics and arrays
(:mod:`~drake_teleop.tasks.valve.arrays`).
:func:`~drake_teleop.tasks.valve.experiment.run_experiment` runs methods x trials.

The names of :mod:`~drake_teleop.tasks.valve.trial_setup` and
:mod:`~drake_teleop.tasks.valve.arrays` listed in ``__all__`` are importable from here
too.
"""

from __future__ import annotations

import time
from pathlib import Path

from drake_teleop.tasks.valve import fits as valve_mappings
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import script as valve_script
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.arrays import (
    force_by_phase,
    trial_arrays,
)
from drake_teleop.tasks.valve.run_options import ValveRunOptions
from drake_teleop.tasks.valve.trial_setup import (
    BLOCK_NAME,
    ReplayExtension,
    camera_operator_factory,
    has_local_valves,
    make_config,
    remote_start_configuration,
)
from drake_teleop.tasks.valve.trial_sim import (
    TrialRun,
    simulate,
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
            (:mod:`~drake_teleop.link.link_config`; default: ideal channel, ``auto``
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
    from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram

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
        from drake_teleop.teleop.split_run import ParallelSides

        split = ParallelSides(build)
        handles, sim = split.handles, split.simulator
        advance = split.advance_to
    else:
        handles = build()
        # Its monitor ends AdvanceTo at the next step on a Ctrl-C (drake_teleop.common.interrupt).
        sim = handles.create_simulator()
        advance = sim.AdvanceTo
    run = TrialRun(
        sc=sc, method=method, trial=trial, mapping=mapping, fit_info=fit_info,
        valves=valves, goals=goals, t_max=t_max, progress=progress, camera=camera,
        watched=watched, refit=refit, config=config, animation=animation,
        extensions=extensions, meshcat=meshcat, replay_html=replay_html,
    )  # fmt: skip
    try:
        return simulate(run, handles, sim, advance, split)
    finally:
        if split is not None:
            split.close()
