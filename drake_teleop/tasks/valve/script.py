"""The scripted operator's plan for the valve task.

The operator sees only the local side: for each valve it moves to a pre-grasp pose,
approaches, closes the gripper on the handle, turns the valve by ``turn_deg`` about its
axis in a few steps, opens and retreats (:func:`task_script`); :func:`to_waypoints` turns
the plan into the :class:`~drake_teleop.operators.scripted.ScriptedOperator`'s waypoints.
"""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_teleop.operators.camera_plan import CameraStep
from drake_teleop.operators.scripted_config import GRIPPER_OPEN_WIDTH, Waypoint
from drake_teleop.tasks.valve.scene.config import ValveSceneConfig
from drake_teleop.tasks.valve.scene.geometry import base_transform, grasp_transforms


@dataclass
class SubGoal:
    """One step of the operator's plan: bring the local end effector to ``X_WE``.

    Attributes:
        X_WE: target pose of the local end effector (a ``RigidTransform``).
        gripper_closed: the gripper command during and after this step.
        duration_s: nominal time of the (minimum-jerk) move to the target.
        position_tolerance_m, angle_tolerance_rad: "arrived" thresholds.
        timeout_s: give up waiting for arrival after this long and move on.
        hold_s: time to stay once arrived (e.g. for the fingers to settle on the handle).
        valve: index of the valve this step works on.
        label: ``"pregrasp"``, ``"approach"``, ``"close"``, ``"turn"``, ``"open"``,
            ``"retreat"`` or ``"home"``.
    """

    X_WE: object
    gripper_closed: bool
    duration_s: float
    position_tolerance_m: float
    angle_tolerance_rad: float
    timeout_s: float
    hold_s: float
    valve: int
    label: str

    @classmethod
    def scaled(
        cls, op, s, X, closed, dur, label, i, tol=None, hold=0.0, angle_tol=None
    ) -> "SubGoal":
        """A step of nominal duration ``dur`` at time scale ``s`` (1 / the trial's speed):
        ``op``'s tolerances unless ``tol`` / ``angle_tol`` are given, and its time-out,
        ``op.timeout_factor`` times the scaled duration plus one second."""
        return cls(
            X,
            closed,
            dur * s,
            tol or op.position_tolerance_m,
            angle_tol or op.angle_tolerance_rad,
            op.timeout_factor * dur * s + 1.0,
            hold * s,
            i,
            label,
        )


@dataclass
class TaskScriptConfig:
    """Timing and tolerances of the scripted operator (scaled by a trial's speed).

    Attributes:
        transfer_s: move from one valve's retreat to the next pre-grasp.
        approach_s: pre-grasp -> grasp (and grasp -> retreat).
        turn_steps: how many waypoints the turn is split into.
        turn_step_s: time of each turn waypoint.
        grip_s: time the gripper is given to close or open.
        position_tolerance_m, angle_tolerance_rad: arrival thresholds (free moves).
        grasp_position_tolerance_m: tighter threshold before closing on the handle.
        turn_angle_tolerance_rad: tighter angle threshold at the end of the turn (the
            operator checks the valve reached its mark before letting go).
        settle_s: how long the operator holds the valve at its mark before opening.
        timeout_factor: a step times out after ``timeout_factor * duration + 1 s``.
    """

    transfer_s: float = 2.0
    approach_s: float = 1.2
    turn_steps: int = 3
    turn_step_s: float = 1.0
    grip_s: float = 0.6
    position_tolerance_m: float = 0.02
    angle_tolerance_rad: float = 0.15
    grasp_position_tolerance_m: float = 0.008
    turn_angle_tolerance_rad: float = 0.02
    settle_s: float = 0.4
    timeout_factor: float = 2.0


def task_script(
    targets_X_WG: list,
    scene: ValveSceneConfig,
    *,
    operator: TaskScriptConfig | None = None,
    speed_scale: float = 1.0,
    valves: list[int] | None = None,
    home_X_WE=None,
    via_points: dict[int, list] | None = None,
) -> list[SubGoal]:
    """The closed-loop plan that turns each valve by ``scene.turn_deg``.

    Args:
        targets_X_WG: the grasp poses the operator aims at, in the LOCAL world (for the
            mapping methods the local valves' grasps; for the direct baseline the remote
            grasps carried back through the base transform).
        scene: for ``turn_deg`` and ``pregrasp_distance``.
        operator: timings and tolerances.
        speed_scale: > 1 is a faster operator.
        valves: which valves, in order (default all).
        home_X_WE: if given, the script ends by returning there.
        via_points: ``{valve index: [p_W, ...]}``: positions (local world) the hand passes
            through, keeping its orientation, after retreating from that valve
            (:func:`operator_via_points`); label ``"via"``.
    """

    op = operator or TaskScriptConfig()
    if speed_scale <= 0:
        raise ValueError(f"speed_scale must be positive, got {speed_scale}")
    order = list(range(len(targets_X_WG))) if valves is None else list(valves)
    for i in order:
        if not 0 <= i < len(targets_X_WG):
            raise ValueError(f"valve index {i} out of range 0..{len(targets_X_WG) - 1}")
    s = 1.0 / speed_scale
    turn = np.deg2rad(scene.turn_deg)
    goals: list[SubGoal] = []

    def add(X, closed, dur, label, i, tol=None, hold=0.0, angle_tol=None):
        goals.append(SubGoal.scaled(op, s, X, closed, dur, label, i, tol, hold, angle_tol))

    for i in order:
        X_WG = targets_X_WG[i]
        # G's z points into the valve, so backing off is along -z of G.
        X_pre = X_WG.multiply(RigidTransform([0.0, 0.0, -scene.pregrasp_distance]))
        add(X_pre, False, op.transfer_s, "pregrasp", i)
        add(X_WG, False, op.approach_s, "approach", i, tol=op.grasp_position_tolerance_m)
        add(X_WG, True, op.grip_s, "close", i, hold=op.grip_s)
        X_turned = X_WG
        for k in range(1, op.turn_steps + 1):
            # The turn is about the valve axis, i.e. G's z axis through the grasp point;
            # turning the valve by +a about V's z turns G by -a about its own z.
            R = RotationMatrix.MakeZRotation(-turn * k / op.turn_steps)
            X_turned = X_WG.multiply(RigidTransform(R, np.zeros(3)))
            last = k == op.turn_steps
            add(
                X_turned,
                True,
                op.turn_step_s,
                "turn",
                i,
                angle_tol=op.turn_angle_tolerance_rad if last else None,
                hold=op.settle_s if last else 0.0,
            )
        add(X_turned, False, op.grip_s, "open", i, hold=op.grip_s)
        add(
            X_turned.multiply(RigidTransform([0.0, 0.0, -scene.pregrasp_distance])),
            False,
            op.approach_s,
            "retreat",
            i,
        )
        for p_W in (via_points or {}).get(i, []):
            X_via = RigidTransform(X_turned.rotation(), np.asarray(p_W, dtype=float))
            add(
                X_via,
                False,
                op.transfer_s,
                "via",
                i,
                tol=op.grasp_position_tolerance_m,
                hold=op.grip_s,
            )
    if home_X_WE is not None:
        add(home_X_WE, False, op.transfer_s, "home", -1)
    return goals


def operator_targets(method: str, scene: ValveSceneConfig, times=None) -> list:
    """The grasp poses the operator aims at, in the local world, for ``method``.

    With a learned mapping the operator sees the local valves and grasps them. With the
    direct baseline the local valves are removed and the operator, watching the remote
    side, aims where the remote valves are relative to the remote robot's base.

    Args:
        times: per valve, the time at which the operator looks at it (a scene with
            ``events`` moves the blocks); ``None``: the start.
    """
    side = "remote" if method == "direct" else "local"
    n = len(scene.local.valves)
    times = [None] * n if times is None else list(times)
    targets = [grasp_transforms(scene, side, t=times[i])[i] for i in range(n)]
    if method == "direct":
        X_lr = base_transform(scene).inverse()
        return [X_lr.multiply(X) for X in targets]
    return targets


def valve_end_times(goals: list[SubGoal], n_valves: int) -> list:
    """Nominal time (the sum of the steps' durations and holds) at which the plan is done
    with each valve (``None`` for valves it skips).

    A block moving between two valves (the scenes' events happen while the hand is in free
    space) has therefore moved by the end of the next valve: aiming at a valve where it is
    at that time aims at where it will be when the hand gets there. (The plan's start
    times would not do: they omit the waits for arrival, about 1 s per valve, so an event
    during a transfer would fall after the next valve's nominal start.)
    """
    out: list = [None] * n_valves
    t = 0.0
    for g in goals:
        t += g.duration_s + g.hold_s
        if 0 <= g.valve < n_valves:
            out[g.valve] = t
    return out


def operator_via_points(method: str, scene: ValveSceneConfig) -> dict[int, list]:
    """The scene's via-points as the operator aims at them (local world), by the valve
    they follow: the local via-points, or for the direct baseline the remote ones carried
    back through the base transform (as :func:`operator_targets` does for the valves)."""
    X_lr = base_transform(scene).inverse()
    out: dict[int, list] = {}
    for v in scene.via_points:
        p = X_lr.multiply(np.asarray(v.remote, float)) if method == "direct" else v.local
        out.setdefault(v.after_valve, []).append(np.asarray(p, dtype=float))
    return out


GRIPPER_OPEN_M = GRIPPER_OPEN_WIDTH
GRIPPER_CLOSED_M = 0.0


def to_waypoints(goals: list[SubGoal]) -> list:
    """The plan as :class:`~drake_teleop.operators.scripted_config.Waypoint` s for the
    ``ScriptedOperator``."""
    return [
        Waypoint(
            pose=g.X_WE,
            duration_s=g.duration_s,
            gripper_width=GRIPPER_CLOSED_M if g.gripper_closed else GRIPPER_OPEN_M,
            position_tolerance=g.position_tolerance_m,
            angle_tolerance=g.angle_tolerance_rad,
            timeout_s=g.timeout_s,
            hold_s=g.hold_s,
            # Where the operator waits for the remote robot to finish re-aligning (only
            # where its ``busy`` input is wired: scenes with events).
            wait_until_ready=g.label == "pregrasp",
        )
        for g in goals
    ]


def camera_steps(goals: list[SubGoal], scene: ValveSceneConfig) -> list:
    """The plan as :class:`~drake_teleop.operators.camera.CameraStep` s.

    ``goals`` come from :func:`task_script` with the grasp poses of the side the operator
    watches (the remote ones for the direct baseline); ``pregrasp``/``approach`` keep
    those targets, the turns become angles from the grasp, ``retreat`` a distance, and
    ``home`` keeps its local target.
    """
    turn = np.deg2rad(scene.turn_deg)
    steps, first, k = [], 0, 0
    for i, g in enumerate(goals):
        if g.label == "pregrasp":
            first, k = i, 0
        if g.label == "turn":
            k += 1
        last_turn = g.label == "turn" and (i + 1 == len(goals) or goals[i + 1].label != "turn")
        steps.append(
            CameraStep(
                label=g.label,
                target=g.X_WE if g.label in ("pregrasp", "approach", "home") else None,
                gripper_width=GRIPPER_CLOSED_M if g.gripper_closed else GRIPPER_OPEN_M,
                duration_s=g.duration_s,
                hold_s=g.hold_s,
                position_tolerance=g.position_tolerance_m,
                angle_tolerance=g.angle_tolerance_rad,
                valve=g.valve,
                turn_rad=0.0,
                first_step=first,
                last_turn=last_turn,
                retreat_m=scene.pregrasp_distance,
            )
        )
        if g.label == "turn":
            steps[-1].turn_rad = k  # the step count for now; scaled below
    for s in steps:
        if s.label == "turn":
            n = sum(1 for t in steps if t.label == "turn" and t.first_step == s.first_step)
            s.turn_rad = turn * s.turn_rad / n
    return steps
