"""The valve experiment: methods x trials, and what a run writes.

:func:`run_experiment` runs the experiment a
:class:`~drake_teleop.tasks.valve.experiment_config.ValveExperimentConfig` describes:
:func:`~drake_teleop.tasks.valve.trial.run_trial` for each method and trial, then
``summary.json``, the logs (``.npz``) and the figures. :func:`load_experiment` loads and
checks what the config names (scene, robots) before anything runs.
"""

from __future__ import annotations

import copy
import dataclasses
import time
import traceback
from pathlib import Path

import numpy as np
from pydrake.geometry import StartMeshcat
from tqdm import tqdm

from drake_teleop.common import interrupt
from drake_teleop.common.errors import InputError
from drake_teleop.common.io import (
    savez_atomic,
    write_json_atomic,
    write_text_atomic,
)
from drake_teleop.common.machine import machine_summary
from drake_teleop.robots import load_robot
from drake_teleop.robots.panda import PANDA_ARM_JOINTS
from drake_teleop.tasks.valve import plots as P
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.config_checks import (
    config_error,
    validate_config,
)
from drake_teleop.tasks.valve.episodes.record import (
    episode_metadata,
    make_recording,
    trial_extension,
)
from drake_teleop.tasks.valve.experiment_config import ValveExperimentConfig
from drake_teleop.tasks.valve.metrics import (
    PAPER_TABLE_II,
    summarize,
)
from drake_teleop.tasks.valve.run_options import choose_parallel_sides
from drake_teleop.tasks.valve.scene.checks import check_scene
from drake_teleop.tasks.valve.scene.config import SceneError, ValveSceneConfig
from drake_teleop.tasks.valve.scene.geometry import cube_grid, grasp_transforms
from drake_teleop.tasks.valve.trial import (
    fit_scene_mapping,
    run_trial,
)
from drake_teleop.teleop.handles import RobotInterfaceError

__all__ = ["TRIAL_STATUSES", "load_experiment", "run_experiment", "write_plots"]

#: A trial's ``status`` in summary.json: ``ok`` it ran to the end; ``failed`` it raised
#: (``error`` holds the one-line message, ``logs/<method>_trial<k>_traceback.txt`` the
#: traceback); ``interrupted`` a stop request ended it (its log, if any, holds what was
#: simulated and says ``complete = False``); ``not_run`` the run stopped before it.
TRIAL_STATUSES = ("ok", "failed", "interrupted", "not_run")


def load_experiment(
    config: ValveExperimentConfig,
    scene: ValveSceneConfig | None = None,
    robots: dict | None = None,
):
    """The scene and robots a config names, loaded and checked against each other.

    Args:
        config: the experiment (checked with :func:`validate_config` first).
        scene: the scene, if already loaded (a rerun's, as its manifest recorded it);
            default: ``config.scene.name`` loaded.
        robots: ``{"local", "remote"}`` robot configs, if already loaded; default: those
            ``config.robots`` names.

    Returns:
        ``(scene, robots)``.

    Raises:
        ConfigError: one line naming the config path (and its option): a bad field, an
            unknown scene or robot, a robot without a gripper, a robot over LCM that is not
            a Panda, more valves than the scene has, grasps outside a robot's workspace.
    """
    validate_config(config)
    if robots is None:
        robots = {}
        for side in ("local", "remote"):
            try:
                robots[side] = load_robot(getattr(config.robots, side))
            except InputError as e:
                raise config_error(f"robots.{side}", str(e)) from None
    for side, robot in robots.items():
        if robot.gripper == "none":
            raise config_error(
                f"robots.{side}", f"the valve task needs a gripper; robot {robot.name!r} has none"
            )
        if getattr(config.interfaces, side).is_lcm and tuple(robot.arm_joints) != PANDA_ARM_JOINTS:
            raise config_error(
                f"robots.{side}",
                f"{robot.name}: a side over LCM speaks Drake's Franka driver messages; only a "
                "Panda can be there",
            )
    if scene is None:
        try:
            scene = valve_scene.load_scene(config.scene.name)
        except SceneError as e:
            raise config_error("scene.name", str(e)) from None
    try:
        check_scene(scene, robots)  # against each side's robot's workspace
    except SceneError as e:
        raise config_error("scene.name", str(e)) from None
    n_valves = len(scene.local.valves)
    if config.scene.valves is not None and not 1 <= config.scene.valves <= n_valves:
        raise config_error(
            "scene.valves", f"must be in 1..{n_valves} (the scene has {n_valves} valves)"
        )
    if config.run.parallel_sides and (
        config.output.meshcat or (scene.events and config.methods != ["direct"])
    ):
        raise config_error(
            "run.parallel_sides",
            "not with --meshcat, nor on a scene whose blocks move (the online re-fit "
            "watches both sides)",
        )
    return scene, robots


@dataclasses.dataclass
class _Run:
    """What every trial of one :func:`run_experiment` shares beside its config."""

    scene: ValveSceneConfig
    robots: dict
    out: Path
    trials: int
    bar: object
    meshcat: object
    recording: object = None


def run_experiment(
    config: ValveExperimentConfig,
    *,
    scene: ValveSceneConfig | None = None,
    robots: dict | None = None,
    trial_params: list[valve_trials.TrialParams] | None = None,
    trial_indices: list[int] | None = None,
    progress: bool = True,
) -> dict:
    """Run ``config.trials`` trials of each of ``config.methods`` and write everything
    into ``config.output.out``.

    The config is checked whole before anything runs (:func:`load_experiment`); the
    scene and the robots are loaded from it unless given.

    Writes ``summary.json``, ``logs/<method>_trial<k>.npz`` (the Drake logs and the
    derived arrays), ``fig6_<method>.png``, ``valve_angles.png``, ``operator_force.png``
    (``output.plots``) and, with ``output.meshcat``, ``replay_<method>.html``; every file
    atomically. With ``record.enabled`` (or ``record.to``), each trial that runs to the
    end is an episode of the LeRobot dataset ``dataset/`` (or ``record.to``), marked
    with its success; a trial that raises or is stopped records none, and the dataset is
    finalized however the run ends, so it loads with every finished episode.
    Each trial's metrics report its channels' packet counts and largest gap and its
    ``mapping_faults``.

    Trials are independent: one that raises is recorded (status ``failed``, its error and
    traceback) and the others go on. A stop request (:mod:`drake_teleop.common.interrupt`) ends the
    running trial's simulation; its log so far is saved (``complete = False``), the rest
    are ``not_run``, and summary.json says ``"complete": false`` with the metrics of the
    finished trials. See :data:`TRIAL_STATUSES`.

    Args:
        config: the experiment; ``output.out`` must be set.
        scene: the scene, if already loaded (a rerun's, as recorded).
        robots: ``{"local", "remote"}`` robot configs, if already loaded.
        trial_params: the trials to run (default: :func:`valve_trials.sample_trials`
            ``(config.trials, config.seed)``); a rerun from a manifest passes the
            recorded ones.
        trial_indices: run only those of the trials (a sweep runs one trial per task,
            with the parameters ``valve --trials N --seed S`` gives it).
        progress: show a progress bar.

    Returns:
        The summary (as written to ``summary.json``).
    """
    scene, robots = load_experiment(config, scene, robots)
    # Auto (None) is decided here, once for the run; the summary says which and why.
    config = copy.deepcopy(config)
    config.run.parallel_sides, layout = choose_parallel_sides(
        config.run.parallel_sides,
        meshcat=config.output.meshcat,
        moving=bool(scene.events) and config.methods != ["direct"],
        camera=config.operator.kind == "camera",
        lcm=config.interfaces.any_lcm,
        record=config.record.active,
    )
    if not config.output.out:
        raise config_error("output.out", "run_experiment needs an output folder")
    out = Path(config.output.out)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    if trial_params is None:
        trial_params = valve_trials.sample_trials(config.trials, config.seed)
    trials = len(trial_params)
    indices = list(range(trials)) if trial_indices is None else sorted(set(trial_indices))
    if any(not 0 <= k < trials for k in indices):
        raise ValueError(f"trial_indices {trial_indices} must lie in 0..{trials - 1}")
    methods = list(config.methods)
    mc = None
    if config.output.meshcat:
        mc = StartMeshcat()
        print(f"Meshcat: {mc.web_url()}")
    per_method: dict[str, list[dict]] = {m: [] for m in methods}
    records: list[dict] = []
    first_arrays: dict[str, dict] = {}
    mappings: dict = {}
    bar = tqdm(
        total=len(methods) * len(indices),
        desc="valve trials",
        unit="trial",
        disable=not progress,
        dynamic_ncols=True,
    )
    recording = make_recording(config, out, robots, scene)
    run = _Run(
        scene=scene,
        robots=robots,
        out=out,
        trials=trials,
        bar=bar,
        meshcat=mc,
        recording=recording,
    )
    t_start = time.perf_counter()
    try:
        for method in methods:
            for k in indices:
                tp = trial_params[k]
                record = {"method": method, "trial_index": k, "trial": dataclasses.asdict(tp)}
                records.append(record)
                if interrupt.requested():
                    record["status"] = "not_run"
                    continue
                try:
                    result = _one_trial(config, run, method, k, tp)
                except RobotInterfaceError:  # a robot over LCM failed: no later trial can run
                    bar.close()
                    raise
                except KeyboardInterrupt:  # no handler installed (library use): stop all the same
                    record["status"] = "interrupted"
                    break
                except Exception as e:  # one trial's failure must not end the experiment
                    record.update(
                        status="failed", error=_one_line(e), **_save_traceback(out, method, k)
                    )
                    bar.update(1)
                    continue
                if result is None:  # stopped while fitting
                    record["status"] = "interrupted"
                    continue
                metrics, arrays, mapping, log_path = result
                record.update(status="ok" if metrics["complete"] else "interrupted", log=log_path)
                if metrics["complete"]:
                    per_method[method].append(metrics)
                else:
                    record["partial_metrics"] = metrics
                if method not in first_arrays:
                    first_arrays[method] = arrays
                    mappings[method] = mapping
                bar.update(1)
            else:
                continue
            break  # a KeyboardInterrupt above
    finally:
        # However the loop ends, the dataset is finalized (LeRobot writes its parquet
        # footers here): it loads with every episode saved so far.
        if recording is not None:
            recording.close()
    bar.close()
    seen = {(r["method"], r["trial_index"]) for r in records}
    for method in methods:  # after a KeyboardInterrupt: the trials never reached
        for k in indices:
            tp = trial_params[k]
            if (method, k) not in seen:
                records.append(
                    {
                        "method": method,
                        "trial_index": k,
                        "trial": dataclasses.asdict(tp),
                        "status": "not_run",
                    }
                )
    counts = {s: sum(r["status"] == s for r in records) for s in TRIAL_STATUSES}
    n_valves = config.scene.valves
    summary = {
        "complete": counts["ok"] + counts["failed"] == len(records),
        "trial_counts": counts,
        "scene": dataclasses.asdict(scene),
        "robots": {side: robot.name for side, robot in robots.items()},
        "seed": config.seed,
        "trials_per_method": trials,
        "valves": list(range(n_valves if n_valves is not None else len(scene.local.valves))),
        "total_wall_s": time.perf_counter() - t_start,
        "interfaces": (
            dataclasses.asdict(config.interfaces) if config.interfaces.any_lcm else None
        ),
        "machine": machine_summary(layout),
        "channel": dataclasses.asdict(config.link.channel),
        "feedback": dataclasses.asdict(config.link.feedback),
        "paper_table_ii": PAPER_TABLE_II,
        # Methods with at least one finished trial; the others are in "trials".
        "methods": {m: summarize(m, per_method[m]) for m in methods if per_method[m]},
        "trial_metrics": per_method,
        "trials": records,
        "config": dataclasses.asdict(config),
    }
    write_json_atomic(out / "summary.json", summary)
    if config.output.plots and first_arrays:
        write_plots(out, scene, first_arrays, mappings)
    return summary


def _one_trial(config: ValveExperimentConfig, run: _Run, method: str, k: int, tp):
    """Fit, simulate and log one trial; ``None`` if a stop request came during the fit."""
    sc = valve_trials.perturb_scene(run.scene, tp)
    bar, trials, out, mc = run.bar, run.trials, run.out, run.meshcat
    bar.set_postfix_str(f"{method} {k + 1}/{trials}: fitting")
    t0 = time.perf_counter()
    mapping, info = fit_scene_mapping(config, method, sc)
    if interrupt.requested():
        return None
    info = {**info, "fit_wall_s": time.perf_counter() - t0}
    last = [0.0]

    def prog(t, t_max):
        # Redraw at most twice a second: a postfix refresh costs a terminal write.
        now = time.perf_counter()
        if now - last[0] > 0.5:
            last[0] = now
            bar.set_postfix_str(f"{method} {k + 1}/{trials}: t = {t:5.1f} s")

    if mc is not None:
        mc.Delete()
    extensions = []
    if run.recording is not None:
        n_valves = config.scene.valves or len(sc.local.valves)
        extensions.append(trial_extension(run.recording, method, sc, run.robots, n_valves))
    try:
        metrics, arrays, logs = run_trial(
            run.scene,
            method,
            tp,
            config,
            robots=run.robots,
            mapping=mapping,
            fit_info=info,
            meshcat=mc,
            progress=prog,
            replay_html=out / f"replay_{method}.html" if (mc is not None and k == 0) else None,
            extensions=extensions,
        )
    except BaseException:  # a trial that raised is not an episode
        if run.recording is not None:
            run.recording.discard()
        raise
    metrics["trial_index"] = k
    if run.recording is not None:
        # A trial stopped part-way is no episode; one that ran out is, with its success.
        index = run.recording.end(
            episode_metadata(config, method, k, tp, run.robots, metrics, run.scene),
            keep=metrics["complete"],
            mapping=mapping,
        )
        metrics["episode_index"] = index
    log_path = out / "logs" / f"{method}_trial{k}.npz"
    savez_atomic(
        log_path,
        **logs,
        **{f"arrays_{n}": v for n, v in arrays.items()},
        complete=np.array(metrics["complete"]),
    )
    return metrics, arrays, mapping, str(log_path.relative_to(out))


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split()) or "(no message)"
    return f"{type(e).__name__}: {text}"


def _save_traceback(out: Path, method: str, k: int) -> dict:
    path = out / "logs" / f"{method}_trial{k}_traceback.txt"
    try:
        write_text_atomic(path, traceback.format_exc())
    except OSError:
        return {}
    return {"traceback": str(path.relative_to(out))}


def write_plots(
    out: Path, scene: ValveSceneConfig, first_arrays: dict, mappings: dict
) -> list[Path]:
    """The PNG figures of one run (first trial of each method)."""

    paths = []
    center = np.mean([X.translation() for X in grasp_transforms(scene, "local")], axis=0)
    grid = cube_grid(center + [0.0, 0.0, 0.05], half_size=0.2, n=5)
    for method, a in first_arrays.items():
        paths.append(
            P.plot_workspace_mapping(
                out / f"fig6_{method}.png",
                a,
                mappings[method],
                grid,
                title=f"{method}: local (left) and remote (right) workspaces, end-effector paths",
            )
        )
    paths.append(P.plot_valve_angles(out / "valve_angles.png", first_arrays))
    paths.append(P.plot_operator_force(out / "operator_force.png", first_arrays))
    return paths
