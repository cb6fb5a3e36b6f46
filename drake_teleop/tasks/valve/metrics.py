"""Metrics of the valve experiment (paper Table II analog): per trial, then per method.

Drake-free: everything here works on the arrays a trial's logs were turned into (see
:mod:`drake_teleop.tasks.valve.plots` for their names).
"""

from __future__ import annotations

import math

import numpy as np

#: Paper Table II (mean +- std over ten trials with a human operator on real Pandas).
PAPER_TABLE_II = {
    "iterative": {"duration_s": (101.0, 18.0), "interaction_force_n": (1.12, 0.21)},
    "nn": {"duration_s": (96.0, 16.0), "interaction_force_n": (0.81, 0.14)},
    "direct": {"duration_s": (195.0, 26.5), "interaction_force_n": (1.05, 0.15)},
}

#: A valve counts as turned when it reached this angle (deg).
SUCCESS_ANGLE_DEG = 85.0

#: Keys of each method's entry in summary.json.
SUMMARY_KEYS = (
    "method",
    "trials",
    "duration_s",
    "interaction_force_n",
    "remote_valve_angles_deg",
    "local_valve_angles_deg",
    "success_rate",
    "tracking_error_m",
    "peak_remote_speed_mps",
    "mapping_eval_ms",
    "real_time_factor",
)


def trial_metrics(a: dict, *, t_end: float | None = None, valves: list[int] | None = None) -> dict:
    """Metrics of one trial from its arrays.

    Args:
        a: arrays with ``t``, ``p_local``, ``p_remote``, ``v_remote`` (T, 3), ``p_ref``
            (T, 3) the remote controller's reference (the mapped local pose), ``force``
            (T, 3), ``local_angles``/``remote_angles`` (T, n), ``tau_ratio`` (T,) the max
            over joints of ``|tau| / limit`` for both robots.
        t_end: the task's end (the script finished); the force statistics cover
            ``[0, t_end]``. Default: the whole log.
        valves: the valves the task turned (default all); success counts only these.

    Returns:
        Plain floats and lists (JSON-ready). Angles of removed local valves are ``None``.
    """
    t = np.asarray(a["t"])
    t_end = float(t[-1]) if t_end is None else float(t_end)
    m = t <= t_end + 1e-9
    f = np.linalg.norm(np.asarray(a["force"])[m], axis=1)
    err = np.linalg.norm(np.asarray(a["p_remote"])[m] - np.asarray(a["p_ref"])[m], axis=1)
    speed = np.linalg.norm(np.asarray(a["v_remote"])[m], axis=1)
    remote = np.rad2deg(np.asarray(a["remote_angles"])[-1])
    local = np.rad2deg(np.asarray(a["local_angles"])[-1])
    valves = list(range(len(remote))) if valves is None else list(valves)
    return {
        "duration_s": t_end,
        "force_mean_n": float(f.mean()),
        "force_std_n": float(f.std()),
        "force_max_n": float(f.max()),
        "remote_valve_angles_deg": [float(x) for x in remote],
        "local_valve_angles_deg": [None if not np.isfinite(x) else float(x) for x in local],
        "task_valves": valves,
        "all_remote_turned": bool((remote[valves] >= SUCCESS_ANGLE_DEG).all()),
        "tracking_error_m": float(err.mean()),
        "tracking_error_max_m": float(err.max()),
        "peak_remote_speed_mps": float(speed.max()),
        "max_torque_ratio": float(np.max(a["tau_ratio"])),
    }


def _ms(values) -> dict:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"mean": None, "std": None}
    return {"mean": float(v.mean()), "std": float(v.std())}


def _phase_means(per_trial: list[dict]) -> dict:
    """Mean over trials of each phase's mean force (trials without the phase left out)."""
    labels = dict.fromkeys(k for d in per_trial for k in d)
    return {k: float(np.mean([d[k] for d in per_trial if k in d])) for k in labels}


def summarize(method: str, trials: list[dict]) -> dict:
    """One method's summary.json entry from its trials' metrics.

    ``interaction_force_n`` is the mean over trials of each task's mean force and the mean
    of each task's standard deviation over time ("mean +- std over the task");
    ``across_trials_std`` is the spread of the per-trial means. ``duration_s`` is mean +-
    std across trials.
    """
    if not trials:
        raise ValueError(f"no trials to summarize for {method}")
    fm = [r["force_mean_n"] for r in trials]
    return {
        "method": method,
        "trials": len(trials),
        "duration_s": _ms(r["duration_s"] for r in trials),
        "interaction_force_n": {
            "mean": float(np.mean(fm)),
            "std": float(np.mean([r["force_std_n"] for r in trials])),
            "across_trials_std": float(np.std(fm)),
        },
        "remote_valve_angles_deg": [r["remote_valve_angles_deg"] for r in trials],
        "local_valve_angles_deg": [r["local_valve_angles_deg"] for r in trials],
        "success_rate": float(np.mean([r["all_remote_turned"] for r in trials])),
        "worst_remote_angle_deg": float(
            min(r["remote_valve_angles_deg"][i] for r in trials for i in r["task_valves"])
        ),
        "valve_success_rate": float(
            np.mean([a >= SUCCESS_ANGLE_DEG for r in trials for a in r["remote_valve_angles_deg"]])
        ),
        "tracking_error_m": _ms(r["tracking_error_m"] for r in trials),
        "peak_remote_speed_mps": {
            "max": float(max(r["peak_remote_speed_mps"] for r in trials)),
            **_ms(r["peak_remote_speed_mps"] for r in trials),
        },
        "mapping_eval_ms": _ms(r["mapping_eval_ms"] for r in trials),
        "real_time_factor": _ms(r["real_time_factor"] for r in trials),
        "cpu_real_time_factor": _ms(r.get("cpu_real_time_factor") for r in trials),
        "max_torque_ratio": float(max(r["max_torque_ratio"] for r in trials)),
        "timeouts": [r.get("timeouts") for r in trials],
        "jacobian_sv_max": max(r.get("jacobian_sv_max", float("nan")) for r in trials),
        "jacobian_sv_min": min(r.get("jacobian_sv_min", float("nan")) for r in trials),
        "fit": [r.get("fit") for r in trials],
        "force_by_phase_n": _phase_means([r.get("force_by_phase_n") or {} for r in trials]),
    }


def format_table(summary: dict) -> str:
    """The Table II analog beside the paper's figures, as text."""
    methods = list(summary["methods"])
    w = 24
    lines = [f"{'':34s}" + "".join(f"{m:>{w}s}" for m in methods)]

    def row(label, cell):
        lines.append(f"{label:34s}" + "".join(f"{cell(m):>{w}s}" for m in methods))

    def pm(d, fmt):
        return "n/a" if d.get("mean") is None else f"{d['mean']:{fmt}} +- {d['std']:{fmt}}"

    s = summary["methods"]
    row("task duration (s), this run", lambda m: pm(s[m]["duration_s"], ".1f"))
    row(
        "task duration (s), paper",
        lambda m: (
            "{:.0f} +- {:.1f}".format(*PAPER_TABLE_II[m]["duration_s"])
            if m in PAPER_TABLE_II
            else ""
        ),
    )
    row("interaction force (N), this run", lambda m: pm(s[m]["interaction_force_n"], ".2f"))
    row(
        "interaction force (N), paper",
        lambda m: (
            "{:.2f} +- {:.2f}".format(*PAPER_TABLE_II[m]["interaction_force_n"])
            if m in PAPER_TABLE_II
            else ""
        ),
    )
    row(
        "trials with all remote >= 85 deg",
        lambda m: f"{s[m]['success_rate'] * 100:.0f} % of {s[m]['trials']}",
    )
    row("worst remote valve angle (deg)", lambda m: f"{s[m]['worst_remote_angle_deg']:.1f}")
    row(
        "remote tracking error (mm)",
        lambda m: pm(
            {k: (None if v is None else 1e3 * v) for k, v in s[m]["tracking_error_m"].items()},
            ".1f",
        ),
    )
    row("peak remote ee speed (m/s)", lambda m: f"{s[m]['peak_remote_speed_mps']['max']:.2f}")
    row("mapping eval per call (ms)", lambda m: pm(s[m]["mapping_eval_ms"], ".3f"))
    row("real-time factor (wall)", lambda m: pm(s[m]["real_time_factor"], ".2f"))
    row("real-time factor (CPU time)", lambda m: pm(s[m]["cpu_real_time_factor"], ".2f"))
    row("max |tau| / limit", lambda m: f"{s[m]['max_torque_ratio']:.2f}")
    row(
        "mapping stretch along path (sv of J)",
        lambda m: f"{s[m]['jacobian_sv_min']:.2f} .. {s[m]['jacobian_sv_max']:.2f}",
    )
    machine = summary.get("machine")
    if machine:
        # Real-time factors mean little without the machine and the process layout.
        lines.append(
            f"(real-time factors on {machine.get('cpu_model', 'an unnamed CPU')}, "
            f"{machine.get('cpus')} CPUs, load {machine.get('load_avg_1min', 0):.1f}, "
            f"{machine.get('process_layout', 'one process')})"
        )
    return "\n".join(lines)
