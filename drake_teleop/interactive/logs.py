"""What an interactive session's logs tell: its summary (``summary.json``), the simulated
time reached at a wall-clock instant, and when the remote reference answered a page input
(the latency figures of BENCHMARKS.md and tests/test_interactive.py)."""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_teleop.common.io import jsonable
from drake_teleop.common.machine import machine_summary
from drake_teleop.tasks.valve.arrays import fit_summary


def session_summary(session, logs, reason, t_end, wall, cpu, behind_s) -> dict:
    """What a session did: valve angles, operator force, durations (``scene``: ``None``
    and no valves in a pick-and-place task's session)."""
    valves = {}
    n_valves = 0 if session.scene is None else len(session.scene.local.valves)
    for side in ("local", "remote"):
        angles = {}
        for i in range(n_valves):
            name = f"{side}_valve{i}_state"
            if name in logs and len(logs[name]):
                a = np.rad2deg(logs[name][:, 0])
                angles[f"valve{i}"] = {"final_deg": a[-1], "max_abs_deg": np.abs(a).max()}
        valves[side] = angles
    f = np.linalg.norm(logs["operator_wrench"][:, 3:], axis=1)
    tau = np.linalg.norm(logs["operator_wrench"][:, :3], axis=1)
    target = logs["operator_hand_target"]
    moves = int(np.count_nonzero(np.any(np.diff(target, axis=0) != 0, axis=1)))
    summary = {
        "method": session.method,
        "scene": None if session.scene is None else dataclasses.asdict(session.scene),
        "stop_reason": reason,
        # False: a signal (Ctrl-C, SIGTERM) ended the session, not its duration or Stop.
        "complete": not reason.startswith("interrupted"),
        "duration": {
            "sim_time_s": t_end,
            "wall_time_s": wall,
            "real_time_factor": t_end / wall if wall > 0 else None,
            "cpu_time_s": cpu,
            "behind_real_time_wall_s": behind_s,
        },
        "valve_angles": valves,
        "operator_force": {
            "mean_N": f.mean() if len(f) else None,
            "max_N": f.max() if len(f) else None,
            "final_N": f[-1] if len(f) else None,
            "max_torque_Nm": tau.max() if len(tau) else None,
        },
        "hand_target_changes": moves,
        "gripper_width_m": {
            side: logs[f"{side}_gripper_width"][-1, 0] for side in ("local", "remote")
        },
        "fit": fit_summary(session.mapping, session.fit_info),
        "machine": machine_summary("one process: both sides and the page's server"),
    }
    return jsonable(summary)


def sim_time_of(logs: dict, wall: float) -> float:
    """The simulated time a session had reached at wall-clock time ``wall`` (from its
    logs' per-step ``wall_clock``)."""
    k = np.searchsorted(logs["wall_clock"], wall)
    return float(logs["wall_clock_t"][min(k, len(logs["wall_clock_t"]) - 1)])


def reference_response(logs: dict, t_input_wall: float, direction, threshold: float = 1e-4):
    """When the remote reference first answered a page input.

    Args:
        logs: a session's logs (``remote_reference_change*`` from the monitor).
        t_input_wall: the input's wall-clock time (``time.time()`` seconds).
        direction: the direction (remote world) the reference is expected to move in.
        threshold: the displacement along ``direction`` (m) that counts as moving.

    Returns:
        ``(wall_s, sim_s)`` of the first reference change after ``t_input_wall`` that
        moved the reference position more than ``threshold`` along ``direction`` from
        where it was at the input, or ``None`` if it never did.
    """
    wall = logs["remote_reference_change_wall"]
    t = logs["remote_reference_change_t"]
    p = logs["remote_reference_change"][:, :3]
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    before = np.nonzero(wall <= t_input_wall)[0]
    if len(before) == 0:
        return None
    p0 = p[before[-1]]
    for k in range(before[-1] + 1, len(wall)):
        if (p[k] - p0) @ u > threshold:
            return float(wall[k]), float(t[k])
    return None


__all__ = ["reference_response", "session_summary", "sim_time_of"]
