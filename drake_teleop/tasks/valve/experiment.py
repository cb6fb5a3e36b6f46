"""The valve experiment: methods x trials, and what a run writes.

:func:`run_experiment` runs :func:`~drake_teleop.tasks.valve.trial.run_trial` for each
method and trial and writes ``summary.json``, the logs (``.npz``) and the figures.
"""

from __future__ import annotations

import dataclasses
import platform
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from drake_teleop.common import interrupt
from drake_teleop.common.io import (
    savez_atomic,
    write_json_atomic,
    write_text_atomic,
)
from drake_teleop.tasks.valve import fits as valve_mappings
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import script as valve_script
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.metrics import (
    PAPER_TABLE_II,
    summarize,
)
from drake_teleop.tasks.valve.run_options import ValveRunOptions
from drake_teleop.tasks.valve.trial import run_trial
from drake_teleop.teleop.bilateral import RobotInterfaceError

__all__ = ["TRIAL_STATUSES", "run_experiment", "write_plots"]

#: A trial's ``status`` in summary.json: ``ok`` it ran to the end; ``failed`` it raised
#: (``error`` holds the one-line message, ``logs/<method>_trial<k>_traceback.txt`` the
#: traceback); ``interrupted`` a stop request ended it (its log, if any, holds what was
#: simulated and says ``complete = False``); ``not_run`` the run stopped before it.
TRIAL_STATUSES = ("ok", "failed", "interrupted", "not_run")


def _machine() -> dict:
    import os

    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "load_avg_1min": os.getloadavg()[0],
    }


def run_experiment(
    scene: valve_scene.ValveSceneConfig,
    methods,
    *,
    trials: int = 2,
    seed: int = 0,
    out: Path,
    valves: list[int] | None = None,
    meshcat: bool = False,
    use_cache: bool = True,
    plots: bool = True,
    progress: bool = True,
    operator: valve_script.TaskScriptConfig | None = None,
    trial_params: list[valve_trials.TrialParams] | None = None,
    interfaces=None,
    trial_indices: list[int] | None = None,
    fit_options: dict | None = None,
    robots: dict | None = None,
    channel=None,
    feedback=None,
    safety=None,
    options: ValveRunOptions | None = None,
) -> dict:
    """Run ``trials`` trials of each method and write everything into ``out``.

    ``trial_indices`` runs only those of the trials (a sweep runs one trial per task, with
    the parameters ``valve --trials N --seed S`` gives it); ``fit_options`` maps a method
    (``"iterative"``, ``"nn"``) to overrides of its fit settings
    (:func:`~drake_teleop.tasks.valve.fits.fit_mapping`). ``robots`` maps
    ``"local"`` / ``"remote"`` to a :class:`~drake_teleop.robots.RobotConfig` (default the
    Panda on both sides); the scene is checked against their workspaces before anything
    runs.

    ``options`` (reference rate and latency, local damping and posture spring, operator)
    go to every trial; a non-default one is recorded in the summary as ``options``.

    Writes ``summary.json``, ``logs/<method>_trial<k>.npz`` (the Drake logs and the
    derived arrays), ``fig6_<method>.png``, ``valve_angles.png``, ``operator_force.png``
    and, with ``meshcat``, ``replay_<method>.html``; every file atomically.
    ``interfaces`` (a :class:`~drake_teleop.hardware.options.RobotInterfaces`) puts robots
    on LCM.

    Trials are independent: one that raises is recorded (status ``failed``, its error and
    traceback) and the others go on. A stop request (:mod:`drake_teleop.common.interrupt`) ends the
    running trial's simulation; its log so far is saved (``complete = False``), the rest
    are ``not_run``, and summary.json says ``"complete": false`` with the metrics of the
    finished trials. See :data:`TRIAL_STATUSES`.

    Args:
        trial_params: the trials to run (default: :func:`valve_trials.sample_trials`
            ``(trials, seed)``); a rerun from a manifest passes the recorded ones.

    ``channel``, ``feedback`` and ``safety`` (the link layer's configs, default ideal)
    go to every trial; each trial's metrics report its channels' packet counts and
    largest gap and its ``mapping_faults``.

    Returns:
        The summary (as written to ``summary.json``).
    """
    from tqdm import tqdm

    from drake_teleop.robots import load_robot

    robots = {
        side: (robots or {}).get(side) or load_robot("panda", check=False)
        for side in ("local", "remote")
    }
    valve_scene.check_scene(scene, robots)
    out = Path(out)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    if trial_params is None:
        trial_params = valve_trials.sample_trials(trials, seed)
    trials = len(trial_params)
    indices = list(range(trials)) if trial_indices is None else sorted(set(trial_indices))
    if any(not 0 <= k < trials for k in indices):
        raise ValueError(f"trial_indices {trial_indices} must lie in 0..{trials - 1}")
    mc = None
    if meshcat:
        from pydrake.geometry import StartMeshcat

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
    t_start = time.perf_counter()
    for method in methods:
        for k in indices:
            tp = trial_params[k]
            record = {"method": method, "trial_index": k, "trial": dataclasses.asdict(tp)}
            records.append(record)
            if interrupt.requested():
                record["status"] = "not_run"
                continue
            try:
                result = _one_trial(
                    scene,
                    method,
                    k,
                    tp,
                    out,
                    bar,
                    trials,
                    mc,
                    valves,
                    operator,
                    use_cache,
                    interfaces,
                    fit_options or {},
                    robots,
                    {"channel": channel, "feedback": feedback, "safety": safety},
                    options,
                )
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
    summary = {
        "complete": counts["ok"] + counts["failed"] == len(records),
        "trial_counts": counts,
        "scene": dataclasses.asdict(scene),
        "robots": {side: robot.name for side, robot in robots.items()},
        "seed": seed,
        "trials_per_method": trials,
        "valves": valves if valves is not None else list(range(len(scene.local.valves))),
        "total_wall_s": time.perf_counter() - t_start,
        "interfaces": None if interfaces is None else dataclasses.asdict(interfaces),
        "machine": _machine(),
        "channel": dataclasses.asdict(channel) if channel is not None else None,
        "feedback": dataclasses.asdict(feedback) if feedback is not None else None,
        "paper_table_ii": PAPER_TABLE_II,
        # Methods with at least one finished trial; the others are in "trials".
        "methods": {m: summarize(m, per_method[m]) for m in methods if per_method[m]},
        "trial_metrics": per_method,
        "trials": records,
    }
    if options is not None and not options.is_default():
        summary["options"] = dataclasses.asdict(options)
    write_json_atomic(out / "summary.json", summary)
    if plots and first_arrays:
        write_plots(out, scene, first_arrays, mappings)
    return summary


def _one_trial(
    scene,
    method,
    k,
    tp,
    out,
    bar,
    trials,
    mc,
    valves,
    operator,
    use_cache,
    interfaces,
    fit_options,
    robots,
    link,
    options,
):
    """Fit, simulate and log one trial; ``None`` if a stop request came during the fit."""
    sc = valve_trials.perturb_scene(scene, tp)
    bar.set_postfix_str(f"{method} {k + 1}/{trials}: fitting")
    t0 = time.perf_counter()
    mapping, info = valve_mappings.fit_mapping(
        method,
        sc,
        cache_dir=None if use_cache else False,
        nn_settings=fit_options.get("nn"),
        iterative_settings=fit_options.get("iterative"),
    )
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
    metrics, arrays, logs = run_trial(
        scene,
        method,
        tp,
        mapping=mapping,
        fit_info=info,
        valves=valves,
        operator=operator,
        meshcat=mc,
        progress=prog,
        replay_html=out / f"replay_{method}.html" if (mc is not None and k == 0) else None,
        interfaces=interfaces,
        robots=robots,
        **link,
        options=options,
    )
    metrics["trial_index"] = k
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
    out: Path, scene: valve_scene.ValveSceneConfig, first_arrays: dict, mappings: dict
) -> list[Path]:
    """The PNG figures of one run (first trial of each method)."""
    from drake_teleop.tasks.valve import plots as P

    paths = []
    center = np.mean(
        [X.translation() for X in valve_scene.grasp_transforms(scene, "local")], axis=0
    )
    grid = valve_scene.cube_grid(center + [0.0, 0.0, 0.05], half_size=0.2, n=5)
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
