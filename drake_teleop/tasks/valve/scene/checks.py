"""Checks of a valve scene: what the experiment cannot run, named before it starts.

:func:`check_scene` rejects bad numbers, valves too close for the hand, and grasp points,
via-points or moved blocks outside a robot's comfortable workspace, with a
:class:`~drake_teleop.tasks.valve.scene.config.SceneError` naming the field.
"""

import numpy as np

from drake_teleop.common.pose_config import PoseConfig
from drake_teleop.robots import load_robot
from drake_teleop.tasks.valve.scene.config import (
    FIT_POINTS,
    SceneError,
    ValveSceneConfig,
)
from drake_teleop.tasks.valve.scene.geometry import (
    grasp_transforms,
    moving_box_config,
    valve_transforms,
)

__all__ = ["HAND_SWEEP_RADIUS", "MAX_COORDINATE_M", "check_scene"]

#: Half-diagonal of the Panda hand's body (0.06 x 0.2 m) about the tool axis (m).
HAND_SWEEP_RADIUS = 0.105
#: The largest coordinate (m) of a pose in a scene. A scene stands within a robot's
#: reach; a coordinate past this is a typo, and one near 1e308 would swallow the valves'
#: offsets (0.1 m next to 1e308 is lost), so the checks below would name the wrong thing.
MAX_COORDINATE_M = 100.0


def _check_pose(p: PoseConfig, what: str) -> None:
    for name in ("xyz", "rpy_deg"):
        v = np.asarray(getattr(p, name), dtype=float)
        if v.shape != (3,) or not np.isfinite(v).all():
            raise SceneError(f"{what}.{name} must be 3 finite numbers; got {getattr(p, name)}")
    if np.abs(p.xyz).max() > MAX_COORDINATE_M:
        raise SceneError(
            f"{what}.xyz must lie within {MAX_COORDINATE_M:g} m of the origin in each "
            f"coordinate; got {p.xyz}"
        )


def check_scene(scene: ValveSceneConfig, robots: dict | None = None) -> None:
    """Reject a scene the experiment cannot run, naming the problem.

    Both sides must have the same number (>= 2) of valves, finite poses, valves far enough
    apart that the hand turning one clears the others' handles, and every grasp point
    inside the comfortable workspace of that side's robot (its ``workspace`` box, in its
    base frame).

    Args:
        scene: the scene.
        robots: ``{"local": RobotConfig, "remote": RobotConfig}`` (either may be left
            out); default the shipped Panda on both sides.
    """
    robots = dict(robots or {})
    for side in ("local", "remote"):
        if robots.get(side) is None:
            robots[side] = load_robot("panda", check=False)
    if not np.isfinite([scene.turn_deg, scene.pregrasp_distance]).all():
        raise SceneError("turn_deg and pregrasp_distance must be finite")
    try:
        scene.valve.validate()
    except ValueError as e:
        raise SceneError(f"valve: {e}") from None
    if not 0 < abs(scene.turn_deg) <= 180:
        raise SceneError(f"turn_deg must be in (0, 180] in magnitude; got {scene.turn_deg}")
    if not 0.02 < scene.pregrasp_distance < 0.4:
        raise SceneError(
            f"pregrasp_distance must be in (0.02, 0.4) m; got {scene.pregrasp_distance}"
        )
    n = {side: len(getattr(scene, side).valves) for side in ("local", "remote")}
    if n["local"] != n["remote"] or n["local"] < 2:
        raise SceneError(f"both sides need the same number (>= 2) of valves; got {n}")
    for side in ("local", "remote"):
        sc = getattr(scene, side)
        _check_pose(sc.base, f"{side}.base")
        _check_pose(sc.block, f"{side}.block")
        size = np.asarray(sc.block_size, dtype=float)
        if size.shape != (3,) or not (size > 0).all():
            raise SceneError(f"{side}.block_size must be 3 positive numbers; got {sc.block_size}")
        for i, v in enumerate(sc.valves):
            _check_pose(v, f"{side}.valves[{i}]")
            if not np.isfinite(v.handle_deg):
                raise SceneError(f"{side}.valves[{i}].handle_deg must be finite")
        origins = np.array([X.translation() for X in valve_transforms(scene, side)])
        # The hand turning one valve sweeps a circle of the hand's half-diagonal; a
        # neighbour's handle inside it gets knocked back (seen in simulation).
        gap = HAND_SWEEP_RADIUS + 0.5 * scene.valve.handle_length + 0.025
        for i in range(len(origins)):
            for j in range(i):
                d = np.linalg.norm(origins[i] - origins[j])
                if d < gap:
                    raise SceneError(
                        f"{side} valves {j} and {i} are {d:.3f} m apart; the hand turning one "
                        f"({HAND_SWEEP_RADIUS} m sweep radius) would hit the other's handle "
                        f"({scene.valve.handle_length} m long): they need {gap:.3f} m"
                    )
        X_WB = sc.base.transform()
        for i, X_WG in enumerate(grasp_transforms(scene, side)):
            _check_reach(X_WB, X_WG.translation(), f"{side} valve {i}: grasp point", robots[side])
    _check_via_points(scene, robots)
    _check_events(scene, robots)


def _check_events(scene: ValveSceneConfig, robots: dict) -> None:
    for i, e in enumerate(scene.events):
        if e.side not in ("local", "remote"):
            raise SceneError(f"events[{i}].side must be 'local' or 'remote'; got {e.side!r}")
        _check_pose(e.block, f"events[{i}].block")
        if e.block.xyz[2] != 0 or e.block.rpy_deg[0] != 0 or e.block.rpy_deg[1] != 0:
            raise SceneError(
                f"events[{i}].block: only moves in the block's horizontal plane are "
                "supported (z = 0, roll = pitch = 0)"
            )
    if scene.events and scene.fit_points != "grasp":
        raise SceneError("events need fit_points: grasp (the estimates are grasp poses)")
    for side in ("local", "remote"):
        mb = moving_box_config(scene, side)
        if mb is None:
            continue
        try:
            mb.validate(f"{side} block")
        except ValueError as e:
            raise SceneError(f"events: {e}") from None
        X_WB = getattr(scene, side).base.transform()
        t_end = max(m.time_s + m.duration_s for m in mb.moves)
        for j, X_WG in enumerate(grasp_transforms(scene, side, t=t_end)):
            _check_reach(
                X_WB, X_WG.translation(), f"{side} valve {j} after the events", robots[side]
            )


def _check_reach(X_WB, p_WP, what: str, robot) -> None:
    """``p_WP`` inside ``robot``'s comfortable workspace (its box, in the base frame)."""
    p_BP = X_WB.inverse().multiply(np.asarray(p_WP, dtype=float))
    if not robot.workspace.contains(p_BP):
        raise SceneError(
            f"{what} {np.round(p_BP, 3).tolist()} (base frame) is outside the {robot.name} "
            f"robot's comfortable workspace {robot.workspace.describe()}"
        )


def _check_via_points(scene: ValveSceneConfig, robots: dict) -> None:
    if scene.fit_points not in FIT_POINTS:
        raise SceneError(f"fit_points must be one of {FIT_POINTS}; got {scene.fit_points!r}")
    n = len(scene.local.valves)
    for i, v in enumerate(scene.via_points):
        for side in ("local", "remote"):
            p = np.asarray(getattr(v, side), dtype=float)
            if p.shape != (3,) or not np.isfinite(p).all():
                raise SceneError(
                    f"via_points[{i}].{side} must be 3 finite numbers; got {getattr(v, side)}"
                )
            X_WB = getattr(scene, side).base.transform()
            _check_reach(X_WB, p, f"via_points[{i}].{side}", robots[side])
            # A via-point on a grasp would ask the mapping for two things at one place.
            for j, X_WG in enumerate(grasp_transforms(scene, side)):
                d = np.linalg.norm(X_WG.translation() - p)
                if d < 0.05:
                    raise SceneError(
                        f"via_points[{i}].{side} is {d:.3f} m from {side} valve {j}'s grasp "
                        "point; via-points must stand at least 0.05 m from the grasps"
                    )
        if not (isinstance(v.after_valve, int) and 0 <= v.after_valve < n):
            raise SceneError(
                f"via_points[{i}].after_valve must be a valve index in 0..{n - 1}; "
                f"got {v.after_valve!r}"
            )


# ----------------------------------------------------------------------------------------
