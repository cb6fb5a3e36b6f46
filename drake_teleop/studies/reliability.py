"""The reliability study: the valve task under delay, loss and an outage, and start-up
with the remote robot away from its reference (``drake-teleop reliability``).

Every valve row is one trial of the iterative mapping turning the first valve of the
default scene (trial 0 of seed 0: the same operator, friction and valve poses in every
row), so rows differ only in the channel and the feedback law. The start-up rows are
4 s of the bilateral loop without valves, the remote robot 30 cm from the mapped
reference.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from drake_teleop.common import interrupt
from drake_teleop.link.link_config import (
    ChannelConfig,
    FeedbackConfig,
    OutageConfig,
    SafetyConfig,
)
from drake_teleop.mappings import DirectMapping
from drake_teleop.robots.panda import PANDA_TAU_MAX
from drake_teleop.tasks.valve import fits as valve_fits
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve import trials as valve_trials
from drake_teleop.tasks.valve.experiment_config import (
    LinkConfig,
    SceneChoiceConfig,
    ValveExperimentConfig,
)
from drake_teleop.tasks.valve.trial import run_trial
from drake_teleop.teleop.bilateral import MakeBilateralTeleopDiagram
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.teleop.handles import logs_to_dict

__all__ = ["OUTAGE", "startup_run", "study_rows", "run_study", "write_report"]

#: The outage row: 1 s starting mid-turn (the valve turns from about 6 s to 9 s).
OUTAGE = OutageConfig(start_s=7.0, duration_s=1.0)

#: The start-up rows' offset of the mapped reference from the remote robot (m).
STARTUP_OFFSET = (0.0, 0.3, 0.0)


def study_rows(quick: bool) -> list[dict]:
    """The valve rows: ``{"group", "label", "channel", "feedback"}``."""
    delays = (0, 100) if quick else (0, 10, 50, 100, 200)
    rows = []
    for mode in ("full", "auto") + (() if quick else ("none",)):
        for d in delays if mode != "none" else (0, 100, 200):
            rows.append(
                {
                    "group": "delay",
                    "label": f"{d} ms, {mode}",
                    "delay_ms": d,
                    "channel": ChannelConfig(delay_s=d * 1e-3),
                    "feedback": FeedbackConfig(mode=mode),
                }
            )
    losses = ((0.3, 1.0),) if quick else ((0.1, 1.0), (0.3, 1.0), (0.3, 5.0))
    for loss, burst in losses:
        rows.append(
            {
                "group": "loss",
                "label": f"{loss:.0%} loss" + (f", bursts of {burst:g}" if burst > 1 else ""),
                "channel": ChannelConfig(loss=loss, burst_length=burst),
                "feedback": FeedbackConfig(mode="auto"),
            }
        )
    rows.append(
        {
            "group": "outage",
            "label": f"{OUTAGE.duration_s:g} s outage at {OUTAGE.start_s:g} s",
            "channel": ChannelConfig(outages=[OUTAGE]),
            "feedback": FeedbackConfig(mode="auto"),
        }
    )
    return rows


def _valve_row(scene, trial, mapping, info, row) -> dict:
    t0 = time.perf_counter()
    config = ValveExperimentConfig(
        scene=SceneChoiceConfig(valves=1),
        link=LinkConfig(channel=row["channel"], feedback=row["feedback"]),
    )
    m, a, logs = run_trial(scene, "iterative", trial, config, mapping=mapping, fit_info=info)
    t = a["t"]
    end = t <= m["duration_s"] + 1e-9
    force = np.linalg.norm(a["force"], axis=1)[end]
    # Oscillation: the force's part faster than a 0.5 s moving average (N, RMS).
    k = 50
    smooth = np.convolve(force, np.ones(k) / k, mode="same")
    p, q = mapping.forward(a["p_local"], a["q_local"])
    mapped_err = np.linalg.norm(a["p_remote"] - p, axis=1)[end]
    out = {
        "label": row["label"],
        "group": row["group"],
        "delay_ms": row.get("delay_ms"),
        "feedback": row["feedback"].mode,
        "done": m["done"],
        "turned": m["all_remote_turned"],
        "valve_deg": m["remote_valve_angles_deg"][0],
        "duration_s": m["duration_s"],
        "timeouts": m["timeouts"],
        "force_mean_n": m["force_mean_n"],
        "force_max_n": m["force_max_n"],
        "force_oscillation_n": float(np.sqrt(np.mean((force - smooth)[k:-k] ** 2))),
        "tracking_error_m": m["tracking_error_m"],
        "mapped_error_m": float(mapped_err.mean()),
        "mapped_error_max_m": float(mapped_err.max()),
        "channels": m.get("channels"),
        "mapping_faults": m.get("mapping_faults"),
        "failure": m.get("failure"),
        "wall_s": time.perf_counter() - t0,
    }
    if row["group"] == "outage":
        o = row["channel"].outages[0]
        ts = logs["remote_ee_pose_t"]
        during = (ts >= o.start_s) & (ts <= o.start_s + o.duration_s)
        pr = logs["remote_ee_pose"][:, :3]
        p0 = pr[np.searchsorted(ts, o.start_s)]
        out["outage_drift_m"] = float(np.linalg.norm(pr[during] - p0, axis=1).max())
    return out


def startup_run(mode: str, duration: float = 4.0) -> dict:
    """Start-up with the remote robot 30 cm from the mapped reference (no valves).

    ``mode``: ``"none"`` (no safety layer: today's diagram), ``"limiter"`` (the speed
    and acceleration limits, no engage ramp) or ``"engage"`` (the default layer).

    Returns:
        ``peak_reference_speed_mps`` (from 10 ms differences of the remote reference,
        the limiter's sample period, the first from the robot's start pose), the
        limit that applies, the peak remote end effector speed and the joint-torque
        saturation.
    """
    config = BilateralTeleopConfig()
    config.safety = SafetyConfig(enabled=mode != "none", engage=mode == "engage")
    mapping = DirectMapping([1.0, 0.0, 0.0, 0.0], list(STARTUP_OFFSET))
    handles = MakeBilateralTeleopDiagram(config, mapping)
    sim = handles.create_simulator()
    sim.set_monitor(interrupt.simulator_monitor(handles.diagram))
    sim.AdvanceTo(duration)
    logs = logs_to_dict(handles, sim.get_context())
    ts, pr = logs["remote_reference_pose_t"], logs["remote_reference_pose"][:, :3]
    lag = int(round(config.reference_period / config.reference_log_period))
    speed = np.linalg.norm(pr[lag:] - pr[:-lag], axis=1) / (ts[lag:] - ts[:-lag])
    # The first sample counts from where the robot stands: without the engage ramp the
    # reference is 30 cm away from t = 0 on, a jump within one sample period.
    jump = np.linalg.norm(pr[0] - logs["remote_ee_pose"][0, :3]) / config.reference_period
    speed = np.r_[jump, speed]
    s = config.safety
    limit = {"none": None, "limiter": s.max_speed, "engage": s.engage_speed}[mode]
    tau = np.abs(logs["remote_joint_torque"]) / PANDA_TAU_MAX
    return {
        "mode": mode,
        "peak_reference_speed_mps": float(speed.max()),
        "speed_limit_mps": limit,
        "peak_remote_speed_mps": float(
            np.linalg.norm(logs["remote_ee_velocity"][:, 3:], axis=1).max()
        ),
        "max_torque_ratio": float(tau.max()),
        "final_distance_m": float(
            np.linalg.norm(logs["remote_ee_pose"][-1, :3] - logs["remote_reference_pose"][-1, :3])
        ),
    }


def run_study(out: Path, *, quick: bool = False, progress: bool = True) -> dict:
    """Runs every row, writes ``results.json``, ``RELIABILITY.md`` and the plots in ``out``.

    A stop request (:mod:`drake_teleop.common.interrupt`) ends the run in progress; the
    rows finished before it are written, the results marked ``"complete": false`` with
    the signal in ``stop_reason`` (the stopped row is left out: it is not a measurement).
    """
    from tqdm import tqdm

    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    sc = valve_trials.perturb_scene(scene, trial)
    mapping, info = valve_fits.fit_mapping("iterative", sc)
    rows = study_rows(quick)
    modes = ("none", "limiter", "engage")
    bar = tqdm(total=len(rows) + len(modes), desc="reliability", unit="run", disable=not progress)
    t_start = time.perf_counter()
    load_start = os.getloadavg()[0]
    valve_results = []
    for row in rows:
        if interrupt.requested():
            break
        bar.set_postfix_str(row["label"])
        result = _valve_row(scene, trial, mapping, info, row)
        if not interrupt.requested():
            valve_results.append(result)
        bar.update(1)
    startup = []
    for mode in modes:
        if interrupt.requested():
            break
        bar.set_postfix_str(f"start-up, {mode}")
        result = startup_run(mode)
        if not interrupt.requested():
            startup.append(result)
        bar.update(1)
    bar.close()
    results = {
        "command": "drake-teleop reliability" + (" --quick" if quick else ""),
        "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "load_avg_1min_start": load_start,
        },
        "total_wall_s": time.perf_counter() - t_start,
        "complete": not interrupt.requested(),
        "stop_reason": interrupt.reason(),
        "valve": valve_results,
        "startup": startup,
        "defaults": {
            "safety": dataclasses.asdict(SafetyConfig()),
            "feedback": dataclasses.asdict(FeedbackConfig()),
        },
    }
    results["machine"]["load_avg_1min_end"] = os.getloadavg()[0]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=2))
    _plot(out / "reliability_force.png", valve_results)
    write_report(out / "RELIABILITY.md", results)
    return results


def _plot(path: Path, rows: list[dict]) -> Path:
    # Deferred: matplotlib (with its Agg backend) loads only when a figure is drawn.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for mode, style in (("full", "o-"), ("auto", "s-"), ("none", "^--")):
        r = [x for x in rows if x["group"] == "delay" and x["feedback"] == mode]
        if not r:
            continue
        d = [x["delay_ms"] for x in r]
        axes[0].plot(d, [x["force_mean_n"] for x in r], style, label=mode)
        axes[1].plot(d, [x["force_max_n"] for x in r], style, label=mode)
    for ax, what in zip(axes, ("mean", "peak"), strict=True):
        ax.set_xlabel("one-way delay (ms)")
        ax.set_ylabel(f"{what} operator force (N)")
        ax.grid(alpha=0.3)
        ax.legend(title="feedback")
    fig.suptitle("Operator force vs delay, one-valve task (iterative mapping)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


DESIGN = """## What the layer does (defaults in `drake_teleop/link/link_config.py`)

- **Channel** (`CommunicationChannel`, one per link: reference, feedback, gripper
  command). The sender samples at the 100 Hz hold period, in step with the hold; each
  packet arrives after `delay + U(0, jitter)` or is lost (independently, or by a
  Gilbert-Elliott chain with the given mean burst), and every packet sent inside an
  outage is lost. The receiver keeps the newest packet by send time. All of it is
  discrete state, seeded (`default_rng([seed, stream, k])` per packet).
- **Delay-aware feedback** (`DelayAwareFeedback`, local side). The local controller's
  force becomes `s K (x_r - x) + K_v (s v_r - v)`: the coupling to the backward-mapped
  remote pose is scaled by `s`, the damping on the local robot's own velocity is kept.
  `full`: `s = 1` (the paper's bilateral law); `none`: `s = 0` (unilateral); `auto`:
  `s = min(1, T0 / T_rt)` with `T_rt` twice the newest feedback packet's measured
  one-way delay and `T0 = 2 K_v / K_p = 67 ms` of the local gains, and `s = 0` while the
  feedback is stale. This is our law, not the paper's: it follows the paper's
  Discussion (under considerable delay the haptic feedback should be decreased, toward
  unilateral control) and keeps `s K T_rt` constant past `T0`, the product that
  delay-dependent passivity conditions for PD-coupled teleoperators bound by the
  damping (Lee & Spong, IEEE T-RO 22(2), 2006). It has not been proved passive here;
  the table above is its measured effect.
- **Reference safety** (`ReferenceSafety`, remote side, per 100 Hz sample): speed
  0.5 m/s and 4 rad/s, acceleration 5 m/s^2 and 30 rad/s^2 (2.5-7 times the one-valve
  trial's peaks, so they never bind there); engage ramp at start and after a stale
  period (0.1 m/s, 0.5 rad/s, from the remote robot's measured pose, handing over
  within 5 mm / 0.05 rad); stale reference (no newer packet for 100 ms): hold the
  measured pose (the impedance controller keeps gravity compensation).
- **Mapping faults** (`MappingFaultGuard`): a mapping evaluation that raises or returns
  a non-finite value is replaced by the last valid one and counted (`mapping_faults`
  in `summary.json`); a trial whose mapping stays faulty for more than 0.5 s fails with
  the reason.
- **Torque guard** (`TorqueGuard`, both arms, between controller and plant): torque
  rate at most 1000 Nm/s (Franka's documented limit) and repulsive walls 0.15 rad inside
  the joint limits (50 Nm/rad, 2 Nm s/rad); the valve trials never come within 0.5 rad.
- With the ideal channel the layer passes every value through unchanged: the default
  one-valve trial's logs equal those of the diagram without it (max difference 0,
  `tests/test_link.py`).
"""


def _f(x, fmt="{:.2f}"):
    return "-" if x is None else fmt.format(x)


def write_report(path: Path, results: dict) -> Path:
    """The markdown tables of :func:`run_study`'s results."""
    lines = [
        "| row | done | valve (deg) | duration (s) | force mean / peak (N) | force oscillation "
        "(N rms) | tracking error (mm) | remote vs mapped local (mm, mean / max) | "
        "packets lost / sent (reference) | largest gap (ms) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results["valve"]:
        ch = (r.get("channels") or {}).get("reference", {})
        lines.append(
            f"| {r['label']} | {'yes' if r['done'] and r['turned'] else 'NO'} | "
            f"{r['valve_deg']:.1f} | {r['duration_s']:.2f} | {r['force_mean_n']:.2f} / "
            f"{r['force_max_n']:.2f} | {r['force_oscillation_n']:.2f} | "
            f"{r['tracking_error_m'] * 1e3:.1f} | {r['mapped_error_m'] * 1e3:.1f} / "
            f"{r['mapped_error_max_m'] * 1e3:.1f} | {ch.get('packets_lost', 0)} / "
            f"{ch.get('packets_sent', 0)} | {ch.get('largest_gap_s', 0.0) * 1e3:.0f} |"
        )
    table = "\n".join(lines)
    outage = [r for r in results["valve"] if r["group"] == "outage"]
    drift = (
        "\n".join(
            f"- {r['label']}: remote drift during the outage "
            f"{r['outage_drift_m'] * 1e3:.2f} mm; task "
            f"{'completed' if r['done'] and r['turned'] else 'NOT completed'}."
            for r in outage
        )
        or "-"
    )
    st = [
        "| start-up | peak reference speed (m/s) | its limit (m/s) | peak remote speed (m/s) "
        "| peak torque / limit | distance left at 4 s (mm) |",
        "|---|---|---|---|---|---|",
    ]
    names = {
        "none": "no safety layer (the reference jumps)",
        "limiter": "speed/acceleration limiter, no engage ramp",
        "engage": "engage ramp (default)",
    }
    for r in results["startup"]:
        st.append(
            f"| {names[r['mode']]} | {r['peak_reference_speed_mps']:.3f} | "
            f"{_f(r['speed_limit_mps'])} | {r['peak_remote_speed_mps']:.3f} | "
            f"{r['max_torque_ratio']:.2f} | {r['final_distance_m'] * 1e3:.1f} |"
        )
    m = results["machine"]
    stopped = (
        ""
        if results.get("complete", True)
        else f"\n**Incomplete: stopped by {results['stop_reason']}; only the rows finished "
        "before it are here.**\n"
    )
    text = f"""# Reliability: the loop under delay, loss and outages
{stopped}
Generated by `{results["command"]}` on {results["date_utc"]} ({m["platform"]}, {m["cpus"]}
CPUs, shared with other jobs: 1-min load average {m["load_avg_1min_start"]:.1f} at the
start, {m["load_avg_1min_end"]:.1f} at the end); {results["total_wall_s"] / 60:.1f} min wall.

Each valve row is one trial of the iterative mapping turning **one valve** (the first
of the default scene; trial 0 of seed 0), with the channel applied to all three links
(reference, feedback, gripper command). "done" means the scripted operator finished and
the remote valve reached 85 deg. Tracking error is the remote end effector against the
reference its controller receives (after channel and safety layer); "remote vs mapped
local" compares it with the mapped local pose at the same instant, so it includes the
delay's lag. Force oscillation is the RMS of the operator force minus its 0.5 s moving
average.

{table}

![operator force vs delay](reliability_force.png)

## Outage

{drift}

## Start-up, remote robot 30 cm from the mapped reference

{chr(10).join(st)}

{DESIGN}
"""
    Path(path).write_text(text)
    return Path(path)
