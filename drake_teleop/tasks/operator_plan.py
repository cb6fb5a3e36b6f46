"""A task's plan as the scripted operator's sub-goals: each step's end-effector target.

:func:`plan_goals` turns the object-relative steps of a task's ``plan`` into
:class:`~drake_teleop.tasks.valve.script.SubGoal` s (the targets of the local end effector,
the gripper, the timings and tolerances of
:class:`~drake_teleop.tasks.valve.script.TaskScriptConfig`), ready for
:func:`~drake_teleop.tasks.valve.script.to_waypoints`. A step aims at frames where they
stand at the start (:func:`~drake_teleop.tasks.schema.geometry.frame_transforms`): on the
local side, or for the ``direct`` baseline on the remote side carried back through the fixed
base transform. For a valve task the sub-goals are those of the valve runner's own script
(:func:`~drake_teleop.tasks.valve.script.task_script`), to the bit (tested).

Step by step (``E`` the end effector, ``F`` the step's frame):

- ``reach``: ``X_WE = X_WF T(offset)``; labelled ``pregrasp`` when the next step reaches
  the same frame, ``approach`` (the grasp's tight tolerance) before a ``grasp``,
  ``retreat`` after a ``release``, else ``reach``. A valve's grasp frame after its turn is
  the turned one (it turns with the handle);
- ``grasp`` / ``release``: close / open the gripper where the hand is (``close``,
  ``open``);
- ``turn``: turn the hand about its own z axis (the valve axis, pointing into the valve)
  by ``-degrees`` in ``turn_steps`` waypoints;
- ``lift``: raise the hand by ``height_m``; ``carry`` and ``place``: bring the hand (and so
  the held object's grasp frame) to ``X_WF T(offset)`` (a carry ends with the grasp's tight
  tolerance and a settle, so that a place goes straight down);
- ``via``: the point, the hand's orientation kept; ``wait``: stay ``duration_s``.
"""

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_teleop.tasks.schema.config import TaskConfig, TaskError
from drake_teleop.tasks.schema.geometry import frame_transforms
from drake_teleop.tasks.valve.script import SubGoal, TaskScriptConfig

__all__ = ["operator_frames", "plan_goals"]


def operator_frames(task: TaskConfig, method: str = "iterative", base=None) -> dict:
    """``{frame name: X_WF}`` in the local world, as the operator aims at them: the local
    frames, or for ``direct`` the remote frames through the base transform."""
    if method != "direct":
        return frame_transforms(task, "local", base)
    X_rl = task.remote.base.transform().multiply(task.local.base.transform().inverse())
    X_lr = X_rl.inverse()
    return {n: X_lr.multiply(X) for n, X in frame_transforms(task, "remote", base).items()}


def plan_goals(
    task: TaskConfig,
    *,
    method: str = "iterative",
    operator: TaskScriptConfig | None = None,
    speed_scale: float = 1.0,
    home_X_WE=None,
    base=None,
) -> list[SubGoal]:
    """The sub-goals of ``task.plan`` for the scripted operator.

    Args:
        method: ``direct`` aims at the remote frames (through the base transform), the
            others at the local ones.
        operator: timings and tolerances (default :class:`TaskScriptConfig`'s).
        speed_scale: > 1 is a faster operator (durations and holds divided by it).
        home_X_WE: if given, the plan ends by returning there (label ``home``).
        base: the folder the task's model files' paths start from.

    Returns:
        The sub-goals; ``valve`` holds the index of the valve object a step works on (in
        the local side's valve order), ``-1`` elsewhere.
    """
    op = operator or TaskScriptConfig()
    if speed_scale <= 0:
        raise ValueError(f"speed_scale must be positive, got {speed_scale}")
    s = 1.0 / speed_scale
    X_WF = operator_frames(task, method, base)
    valves = [o.name for o in task.local.objects if o.model.kind == "valve"]
    goals: list[SubGoal] = []

    def add(X, closed, dur, label, i, tol=None, hold=0.0, angle_tol=None):
        goals.append(SubGoal.scaled(op, s, X, closed, dur, label, i, tol, hold, angle_tol))

    # The hand starts at home; a valve's grasp frame after its turn is where the turn
    # left the hand.
    X, closed, valve, turned = home_X_WE, False, -1, {}
    plan = task.plan
    for k, st in enumerate(plan):
        if X is None and st.step != "reach":
            raise TaskError(
                f"plan[{k}]: a {st.step} step acts where the hand is; start the plan with a "
                "reach (or give the hand's home pose)"
            )
        nxt = plan[k + 1] if k + 1 < len(plan) else None
        prev = plan[k - 1] if k > 0 else None
        if st.frame is not None:
            name = st.frame.rsplit(".", 1)[0] if st.frame.endswith(".grasp") else None
            valve = valves.index(name) if name in valves else -1
            target = X_WF[st.frame]
            if name is not None and name in turned:
                target = turned[name]
            if st.offset is not None:
                target = target.multiply(RigidTransform(np.asarray(st.offset, dtype=float)))
        if st.step == "reach":
            if nxt is not None and nxt.step == "reach" and nxt.frame == st.frame:
                add(target, closed, op.transfer_s, "pregrasp", valve)
            elif nxt is not None and nxt.step == "grasp":
                add(target, closed, op.approach_s, "approach", valve, op.grasp_position_tolerance_m)
            elif prev is not None and prev.step == "release":
                add(target, closed, op.approach_s, "retreat", valve)
            else:
                add(target, closed, op.transfer_s, "reach", valve)
            X = target
        elif st.step == "grasp":
            closed = True
            add(X, True, op.grip_s, "close", valve, hold=op.grip_s)
        elif st.step == "release":
            closed = False
            add(X, False, op.grip_s, "open", valve, hold=op.grip_s)
        elif st.step == "turn":
            valve = valves.index(st.object)
            turn = np.deg2rad(st.degrees)
            X_grasp = X
            for j in range(1, op.turn_steps + 1):
                # Turning the valve by +a about its z turns the hand by -a about its own z.
                R = RotationMatrix.MakeZRotation(-turn * j / op.turn_steps)
                X = X_grasp.multiply(RigidTransform(R, np.zeros(3)))
                last = j == op.turn_steps
                add(
                    X,
                    True,
                    op.turn_step_s,
                    "turn",
                    valve,
                    angle_tol=op.turn_angle_tolerance_rad if last else None,
                    hold=op.settle_s if last else 0.0,
                )
            turned[st.object] = X
        elif st.step == "via":
            side = "remote" if method == "direct" else "local"
            p = np.asarray(getattr(st, side), dtype=float)
            if method == "direct":
                X_rl = task.remote.base.transform().multiply(task.local.base.transform().inverse())
                p = X_rl.inverse().multiply(p)
            X = RigidTransform(X.rotation(), p)
            add(
                X,
                closed,
                op.transfer_s,
                "via",
                valve,
                tol=op.grasp_position_tolerance_m,
                hold=op.grip_s,
            )
        elif st.step == "lift":
            X = RigidTransform(X.rotation(), X.translation() + [0.0, 0.0, st.height_m])
            add(X, True, op.approach_s, "lift", valve)
        elif st.step in ("carry", "place"):
            X = target
            if st.step == "carry":
                # Settle over the target before lowering: a place goes straight down.
                tight = op.grasp_position_tolerance_m
                add(X, closed, op.transfer_s, "carry", valve, tight, hold=op.settle_s)
            else:
                add(X, closed, op.approach_s, "place", valve, op.grasp_position_tolerance_m)
        elif st.step == "wait":
            add(X, closed, 0.0, "wait", valve, hold=st.duration_s)
    if home_X_WE is not None:
        add(home_X_WE, False, op.transfer_s, "home", -1)
    return goals
