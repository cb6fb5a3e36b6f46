"""The camera operator's plan: the steps of :class:`~.camera_operator.CameraOperator`.

A plan is a list of :class:`CameraStep` s (built for the valve task by
:func:`drake_teleop.tasks.valve.script.camera_steps`); the operator system runs it.
"""

from dataclasses import dataclass

#: Labels of the valve task's steps (:class:`drake_teleop.tasks.valve.script.SubGoal`).
LABELS = ("pregrasp", "approach", "close", "turn", "open", "retreat", "home")


@dataclass
class CameraStep:
    """One step of the camera operator's plan.

    Attributes:
        label: one of :data:`LABELS`.
        target: for ``pregrasp``/``approach`` the goal of the watched gripper in the
            watched world; for ``home`` the local end effector's goal in the local world
            (a ``RigidTransform`` or 7-vector); ignored otherwise.
        gripper_width: gripper command during and after the step (m).
        duration_s: time of the step's first movement (minimum jerk).
        hold_s: time to stay once the step is done.
        position_tolerance, angle_tolerance: "looks aligned" thresholds (m, rad).
        valve: index of the valve (its column in the observation), -1 for none.
        turn_rad: for ``turn``, the valve angle this step turns to (from the grasp).
        first_step: index of this valve's first step (where a re-grasp starts over).
        last_turn: this is the valve's last turn step (check the valve's angle after it).
        retreat_m: for ``retreat``, how far to back off along the tool's -z.
    """

    label: str
    target: object = None
    gripper_width: float = 0.0
    duration_s: float = 1.0
    hold_s: float = 0.0
    position_tolerance: float = 0.01
    angle_tolerance: float = 0.1
    valve: int = -1
    turn_rad: float = 0.0
    first_step: int = 0
    last_turn: bool = False
    retreat_m: float = 0.0


__all__ = ["LABELS", "CameraStep"]
