"""One grasp pose per valve vs three points per valve: how well the mapping carries the
turn (the paper's Discussion: "more feature points can be added to describe objects").

Along each valve's turn (handle angle ``theta`` from 0 to ``turn_deg``) two errors of the
mapping are measured, with no simulation:

* ``ee_orientation_error``: the angle between the mapped local grasp orientation
  ``g(x) q_G(theta)`` and the remote grasp orientation ``q'_G(theta)``;
* ``bar_direction_error``: the angle between the mapped handle bar
  ``phi_x(e+(theta)) - phi_x(e-(theta))`` (its two ends carried by the position map) and
  the remote bar at ``theta``. It measures whether the position map turns the valve's
  neighbourhood like the valve, i.e. whether a hand motion along the local bar goes along
  the remote bar.

Run ``python -m drake_teleop.studies.valve_features [--scene NAME]`` for the table of
BENCHMARKS.md.
"""

import argparse
import copy

import numpy as np

from drake_teleop.mappings import quaternion as quat
from drake_teleop.tasks.valve import scene as valve_scene
from drake_teleop.tasks.valve.fits import fit_mapping
from drake_teleop.tasks.valve.scene.config import FIT_POINTS, SceneError, ValveSceneConfig
from drake_teleop.tasks.valve.scene.geometry import (
    fit_poses,
    grasp_transforms,
    handle_end_transforms,
    transforms_to_poses,
)


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.arccos(np.clip(c, -1.0, 1.0))


def turn_errors(mapping, scene: ValveSceneConfig, angles_deg=None) -> dict[str, np.ndarray]:
    """Errors of ``mapping`` along every valve's turn.

    Returns:
        ``{"angles_deg": (T,), "ee_orientation_error": (V, T), "bar_direction_error":
        (V, T), "position_error": (V, T)}``, angles in radians, positions in metres.
    """
    if angles_deg is None:
        angles_deg = np.linspace(0.0, scene.turn_deg, 19)
    angles_deg = np.asarray(angles_deg, dtype=float)
    n = len(scene.local.valves)
    out = {k: np.zeros((n, len(angles_deg))) for k in ("ee", "bar", "pos")}
    for t, a in enumerate(np.deg2rad(angles_deg)):
        local = transforms_to_poses(grasp_transforms(scene, "local", a))
        remote = transforms_to_poses(grasp_transforms(scene, "remote", a))
        p2, q2 = mapping.forward(local.positions, local.quaternions)
        out["ee"][:, t] = quat.angle(q2, remote.quaternions)
        out["pos"][:, t] = np.linalg.norm(p2 - remote.positions, axis=1)
        ends = {
            side: np.array(
                [[X.translation() for X in pair] for pair in handle_end_transforms(scene, side, a)]
            )
            for side in ("local", "remote")
        }
        e_plus = mapping.forward(ends["local"][:, 0], np.tile(quat.IDENTITY, (n, 1)))[0]
        e_minus = mapping.forward(ends["local"][:, 1], np.tile(quat.IDENTITY, (n, 1)))[0]
        out["bar"][:, t] = _angle_between(
            e_plus - e_minus, ends["remote"][:, 0] - ends["remote"][:, 1]
        )
    return {
        "angles_deg": angles_deg,
        "ee_orientation_error": out["ee"],
        "bar_direction_error": out["bar"],
        "position_error": out["pos"],
    }


def compare(scene: ValveSceneConfig, methods=("iterative", "nn"), *, progress=False) -> list:
    """Rows ``(method, fit_points, n_points, fit_s, errors)`` for both ways of describing
    the valves (fit without the NN cache; ``fit_s`` the fit report's training time)."""
    rows = []
    for method in methods:
        for fit_points in FIT_POINTS:
            sc = copy.deepcopy(scene)
            sc.fit_points = fit_points
            mapping, _ = fit_mapping(method, sc, cache_dir=False, progress=progress)
            fit_s = mapping.fit_report.train_time_s
            n_points = len(fit_poses(sc)[0])
            rows.append((method, fit_points, n_points, fit_s, turn_errors(mapping, sc)))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="default", help="shipped scene name or YAML file")
    ap.add_argument("--methods", default="iterative,nn", help="comma-separated methods")
    args = ap.parse_args(argv)
    try:
        scene = valve_scene.load_scene(args.scene)
    except SceneError as e:
        ap.error(str(e))
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in ("iterative", "nn")]
    if bad:
        ap.error(f"--methods: {bad} not in iterative, nn")
    print(
        "| method | valve points | fit points | fit s | EE orientation error along the "
        "turn, mean / max (deg) | mapped bar direction error, mean / max (deg) | "
        "position error, max (mm) |"
    )
    print("|---|---|---|---|---|---|---|")
    for method, fit_points, n, fit_s, e in compare(scene, methods):
        ee, bar = np.rad2deg(e["ee_orientation_error"]), np.rad2deg(e["bar_direction_error"])
        print(
            f"| {method} | {fit_points} | {n} | {fit_s:.2f} | {ee.mean():.2f} / {ee.max():.2f} "
            f"| {bar.mean():.2f} / {bar.max():.2f} | {1e3 * e['position_error'].max():.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
