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

import copy
import time
from pathlib import Path

from pydrake.geometry import MeshcatAnimation

from drake_teleop.hardware.options import RobotInterfaces
from drake_teleop.robots import load_robot
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve import script as valve_script
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.arrays import (
    force_by_phase,
    trial_arrays,
)
from drake_teleop.tasks.valve.experiment_config import (
    FitConfig,
    InterfacesConfig,
    IterativeFitConfig,
    NNFitConfig,
    ValveExperimentConfig,
    fit_overrides,
)
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import ValveSceneConfig
from drake_teleop.tasks.valve.scene.geometry import grasp_transforms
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
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.split_run import ParallelSides

__all__ = [
    "BLOCK_NAME",
    "ReplayExtension",
    "apply_interfaces",
    "fit_scene_mapping",
    "force_by_phase",
    "has_local_valves",
    "make_config",
    "remote_start_configuration",
    "run_trial",
    "trial_arrays",
]


def fit_scene_mapping(
    config: ValveExperimentConfig, method: str, sc, *, cache_dir: Path | None = None
):
    """:func:`~drake_teleop.tasks.valve.fits.fit_mapping` of ``method`` on the (perturbed)
    scene ``sc`` with the config's fit settings (``fit.iterative``, ``fit.nn``) and cache
    choice (``output.use_cache``; ``cache_dir`` default
    :func:`~drake_teleop.tasks.valve.fits.default_cache_dir`)."""
    return valve_fits.fit_mapping(
        method,
        sc,
        cache_dir=cache_dir if config.output.use_cache else False,
        nn_settings=fit_overrides(config.fit.nn, NNFitConfig()),
        iterative_settings=fit_overrides(config.fit.iterative, IterativeFitConfig()),
    )


def apply_interfaces(interfaces: InterfacesConfig, config) -> dict:
    """Puts each side's interface into the bilateral ``config`` (in place); returns the
    keyword arguments of ``MakeBilateralTeleopDiagram`` (the in-process LCMs of fake
    drivers)."""
    for side in ("local", "remote"):
        getattr(config, side).interface = copy.deepcopy(getattr(interfaces, side))
    if not interfaces.any_lcm:
        return {}
    return RobotInterfaces(fake_driver=interfaces.fake_driver).apply(config)


def _refit_settings(config: ValveExperimentConfig, method: str) -> dict:
    if method == "nn":
        return fit_overrides(config.fit.nn_refit, FitConfig().nn_refit)
    return fit_overrides(config.fit.iterative_refit, IterativeFitConfig())


def run_trial(
    scene: ValveSceneConfig,
    method: str,
    trial: valve_trials.TrialParams,
    config: ValveExperimentConfig | None = None,
    *,
    robots: dict | None = None,
    mapping=None,
    fit_info: dict | None = None,
    meshcat=None,
    t_max: float | None = None,
    progress=None,
    replay_html: Path | None = None,
    config_hook=None,
    extensions=(),
    operator_factory=None,
):
    """One trial of one method.

    What the trial is made of comes from ``config``: the valves to turn
    (``scene.valves``), the fit settings and cache (when ``mapping`` is not given), the
    operator (``operator``: its kind, the camera operator's perception, the script's
    timings), how it is simulated (``run``), the link (``link``) and the robots'
    interfaces (``interfaces``). Its ``methods``, ``trials``, ``seed``, ``scene.name`` and
    ``output`` are the experiment's, not read here.

    Args:
        scene: the nominal scene (the trial perturbs it).
        method: ``"iterative"``, ``"nn"`` or ``"direct"``.
        trial: what this trial varies.
        config: the experiment's config (default: the standard run's).
        robots: ``{"local": RobotConfig, "remote": RobotConfig}`` as loaded (default:
            ``config.robots`` loaded); the scene is checked against their workspaces
            first.
        mapping: a mapping fitted on the perturbed scene (fitted here if None).
        fit_info: what the fit reported, stored with the metrics.
        meshcat: a ``Meshcat`` to draw both worlds in (and record a replay).
        t_max: simulated-time cap (default: the script's total with all time-outs).
        progress: ``callable(sim_time_s, t_max)`` called as the simulation advances.
        replay_html: with ``meshcat``, write the self-contained HTML replay here.
        config_hook: ``callable(config)`` that edits the trial's
            ``BilateralTeleopConfig`` before the diagram is built (e.g. another remote
            start).
        extensions: more scene extensions for the diagram (e.g. a recording's,
            :meth:`drake_teleop.recording.session.Recording.extension`).
        operator_factory: ``callable(config)`` giving a ``make_operator`` (see
            :func:`~drake_teleop.teleop.bilateral.MakeBilateralTeleopDiagram`) for the
            trial's ``BilateralTeleopConfig``, instead of the scripted operator (e.g. a
            recorded episode's playback, ``drake-teleop replay``).

    Returns:
        ``(metrics, arrays, logs)``: JSON-ready metrics, the arrays of
        :func:`trial_arrays`, and the raw ``logs_to_dict`` output.
    """
    cfg = ValveExperimentConfig() if config is None else config
    n_valves = cfg.scene.valves
    valves = None if n_valves is None else list(range(n_valves))
    if method not in valve_fits.METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {valve_fits.METHODS}")
    if robots is None:
        robots = {side: load_robot(getattr(cfg.robots, side)) for side in ("local", "remote")}
    check_scene(scene, robots)
    sc = valve_trials.perturb_scene(scene, trial)
    if mapping is None:
        t0 = time.perf_counter()
        mapping, fit_info = fit_scene_mapping(cfg, method, sc)
        fit_info = {**fit_info, "fit_wall_s": time.perf_counter() - t0}
    # The replay recorder first: simulate() finds it there.
    animation, extra, extensions = None, list(extensions), []
    if meshcat is not None:
        animation = MeshcatAnimation(frames_per_second=25)
        extensions.append(ReplayExtension(animation))
    extensions += extra
    config, X_WE0 = make_config(sc, method, mapping, trial, robots=robots, run=cfg.run)
    camera = cfg.operator.kind == "camera"
    if camera and cfg.interfaces.any_lcm:
        raise ValueError("the camera operator drives simulated robots only")
    if camera and sc.events:
        raise ValueError("the camera operator does not follow moving blocks (scene events)")
    for name in ("channel", "feedback", "safety"):
        setattr(config, name, copy.deepcopy(getattr(cfg.link, name)))
    robot_kwargs = apply_interfaces(cfg.interfaces, config)
    if config_hook is not None:
        config_hook(config)
    watched = "remote" if (camera and not has_local_valves(method)) else "local"

    def plan(targets):
        return valve_script.task_script(
            targets,
            sc,
            operator=cfg.operator.script,
            speed_scale=trial.operator_speed_scale,
            valves=valves,
            home_X_WE=X_WE0,
            # The camera operator's plan has no via-points.
            via_points=None if camera else valve_script.operator_via_points(method, sc),
        )

    if camera:  # it aims at the grasps of the side it watches
        goals = plan(grasp_transforms(sc, watched))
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
        make_operator = camera_operator_factory(sc, goals, watched, trial, cfg.operator.camera)
        # Corrections and re-grasps take time the scripted plan does not budget.
        t_max = 3.0 * t_max
    if operator_factory is not None:
        make_operator = operator_factory(config)
    refit = None
    if sc.events and method != "direct":
        refit = valve_fits.online_refit(method, sc, mapping, settings=_refit_settings(cfg, method))

    def build(half=None):
        return MakeBilateralTeleopDiagram(
            config,
            mapping,
            script=None if make_operator is not None else script,
            meshcat=meshcat,
            extensions=extensions,
            refit=refit,
            make_operator=make_operator,
            half=half,
            **robot_kwargs,
        )

    split = None
    if cfg.run.parallel_sides:
        # Each side in its own process, in lockstep at the reference samples: the same
        # floats in less wall time on two free cores (teleop.split_run).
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
