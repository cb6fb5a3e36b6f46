"""A finished trial of the valve experiment as arrays, and the metrics that need more
than those arrays.

:func:`trial_arrays` turns the trial's logs (``logs_to_dict``'s output) into the arrays
that :func:`~drake_teleop.tasks.valve.metrics.trial_metrics` and the plots use; the
others here add what the operator's script (:func:`force_by_phase`), the re-fits
(:func:`reference_steps`) and the mapping (:func:`stretch_along_path`,
:func:`fit_summary`) tell about the trial.
"""

from __future__ import annotations

import numpy as np

from drake_teleop.tasks.valve import script as valve_script
from drake_teleop.tasks.valve.scene.config import ValveSceneConfig
from drake_teleop.tasks.valve.scene.geometry import grasp_transforms

__all__ = [
    "fit_summary",
    "force_by_phase",
    "reference_steps",
    "stretch_along_path",
    "trial_arrays",
]


def trial_arrays(logs: dict, scene: ValveSceneConfig, method: str, torque_limits: dict) -> dict:
    """The arrays the metrics and plots use, from ``logs_to_dict``'s output.

    A side's valve angles come from its ``<side>_valve<i>_state`` logs; a side without
    valves (the direct baseline's local side) gets NaN angles. ``torque_limits`` maps
    each side to its arm's joint torque limits (e.g. the controllers' ``torque_limits``),
    for the ``tau_ratio`` array.
    """
    t = logs["local_ee_pose_t"]
    n = len(scene.local.valves)

    def at(name):  # resample a logger onto the ee-pose times (same period: same samples)
        ts, x = logs[f"{name}_t"], logs[name]
        idx = np.clip(np.searchsorted(ts, t - 1e-9), 0, len(ts) - 1)
        return x[idx]

    angles = {}
    for side in ("local", "remote"):
        names = [f"{side}_valve{i}_state" for i in range(n)]
        logged = [name in logs for name in names]
        if all(logged):
            angles[side] = np.stack([at(name)[:, 0] for name in names], axis=1)
        elif not any(logged):
            angles[side] = np.full((len(t), n), np.nan)
        else:
            raise KeyError(f"only some of the {side} valves are logged: {logged}")
    tau = np.concatenate(
        [np.abs(at(f"{s}_joint_torque")) / torque_limits[s] for s in ("local", "remote")],
        axis=1,
    )
    targets = valve_script.operator_targets(method, scene)
    return {
        "t": t,
        "p_local": logs["local_ee_pose"][:, :3],
        "p_remote": at("remote_ee_pose")[:, :3],
        "v_remote": at("remote_ee_velocity")[:, 3:],
        "p_ref": at("remote_reference_pose")[:, :3],
        "force": at("operator_wrench")[:, 3:],
        "local_angles": angles["local"],
        "remote_angles": angles["remote"],
        "tau_ratio": tau.max(axis=1),
        "valve_local": np.array([X.translation() for X in targets]),
        "valve_remote": np.array([X.translation() for X in grasp_transforms(scene, "remote")]),
        "waypoint": at("operator_waypoint")[:, 0],
        "q_remote": at("remote_ee_pose")[:, 3:],
        "q_local": logs["local_ee_pose"][:, 3:],
        "width_remote": at("remote_gripper_width")[:, 0],
        "width_local": at("local_gripper_width")[:, 0],
    }


def force_by_phase(arrays: dict, goals: list, t_end: float) -> dict:
    """Mean operator force (N) per step label of the script (``pregrasp``, ...), over the
    samples up to ``t_end`` whose current waypoint has that label."""
    t = arrays["t"]
    m = t <= t_end + 1e-9
    f = np.linalg.norm(arrays["force"][m], axis=1)
    idx = arrays["waypoint"][m].astype(int)
    labels = np.array([g.label for g in goals] + ["done"])[np.clip(idx, 0, len(goals))]
    out = {}
    for label in dict.fromkeys(g.label for g in goals):
        sel = labels == label
        if sel.any():
            out[label] = float(f[sel].mean())
    return out


def reference_steps(logs: dict, refits: list, blend_s: float) -> dict:
    """The largest step of the remote reference position between two updates of its
    100 Hz hold (so also between any two 1 ms ticks), inside the swap windows
    ``[t_available, t_available + blend_s]`` and elsewhere."""
    t = logs["remote_reference_pose_t"]
    p = logs["remote_reference_pose"][:, :3]
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    t_mid = t[1:]
    inside = np.zeros(len(step), dtype=bool)
    for r in refits:
        inside |= (t_mid >= r["t_available"]) & (t_mid <= r["t_available"] + blend_s + 1e-9)
    return {
        "max_reference_step_m": float(step[inside].max()) if inside.any() else None,
        "max_reference_step_outside_swaps_m": float(step[~inside].max()) if len(step) else None,
    }


def stretch_along_path(mapping, p_local) -> dict:
    """How much the mapping stretches the operator's motion along the local path.

    The singular values of ``J = d phi_x / dx`` at the visited points: above 1 the remote
    robot must move faster than the local one (and lags more behind it), which the
    operator feels through the impedance coupling.
    """
    sv = np.linalg.svd(mapping.jacobian(p_local[::10]), compute_uv=False)
    return {
        "jacobian_sv_max": float(sv.max()),
        "jacobian_sv_min": float(sv.min()),
        "jacobian_sv_mean_max": float(sv[:, 0].mean()),
    }


def fit_summary(mapping, info) -> dict:
    """The mapping's kind, what its fit reported (``info``) and its fit report's errors,
    train time, convergence and kernels (for the ``fit`` entry of the metrics)."""
    r = mapping.fit_report
    out = {"kind": mapping.kind, **(info or {})}
    if r is not None:
        out.update(
            position_error_m=r.position_error_m,
            orientation_error_rad=r.orientation_error_rad,
            train_time_s=r.train_time_s,
            converged=r.converged,
            kernels=r.kernels,
        )
    return out
