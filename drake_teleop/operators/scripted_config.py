"""The scripted operator's inputs: its waypoints and its arm's parameters.

:class:`OperatorParams` is loadable with ``pydrake.common.yaml.yaml_load_typed``.
"""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from drake_teleop.mappings.poses import UNIT_NORM_TOLERANCE

#: The "open" gripper command (m): 2 mm short of the Panda hand's 80 mm, because fingers
#: resting on their joint limits make Drake's SAP solver about twice as slow per step.
GRIPPER_OPEN_WIDTH = 0.076


@dataclass
class Waypoint:
    """One sub-goal of the operator's script.

    Attributes:
        pose: the hand's goal pose of the local end effector, a ``RigidTransform`` or a
            7-vector ``[p_WE, q_WE (wxyz)]``.
        duration_s: time for the hand target to move there (minimum jerk).
        gripper_width: gripper opening commanded on arrival (m); interpolated like the pose.
        position_tolerance: arrival tolerance on ``||p_WE - p_goal||`` (m).
        angle_tolerance: arrival tolerance on the rotation angle to the goal (rad).
        timeout_s: after the motion, the longest wait for arrival before moving on anyway.
        hold_s: time to stay after arrival (or timeout) before moving on, e.g. for the
            gripper to close.
        wait_until_ready: also stay (after ``hold_s``) while the operator's ``busy``
            input is 1, e.g. at a pre-grasp pose while the remote robot re-aligns to a
            new mapping; ignored where ``busy`` is not connected.
    """

    pose: object
    duration_s: float = 2.0
    gripper_width: float = GRIPPER_OPEN_WIDTH
    position_tolerance: float = 0.01
    angle_tolerance: float = 0.1
    timeout_s: float = 5.0
    hold_s: float = 0.0
    wait_until_ready: bool = False


@dataclass
class OperatorParams:
    """The operator's arm impedance and limits (loadable with ``yaml_load_typed``).

    Attributes:
        stiffness: translational stiffness of the hand (N/m).
        damping: translational damping (N s/m) on the velocity relative to the target.
        rot_stiffness: rotational stiffness (Nm/rad of rotation angle).
        rot_damping: rotational damping (Nm s/rad).
        max_force: saturation of the force norm (N).
        max_torque: saturation of the torque norm (Nm).
        update_period: period (s) of the script's advance logic.
        initial_gripper_width: gripper command before the first waypoint (m).
    """

    stiffness: float = 300.0
    damping: float = 30.0
    rot_stiffness: float = 10.0
    rot_damping: float = 0.5
    max_force: float = 30.0
    max_torque: float = 3.0
    update_period: float = 0.01
    initial_gripper_width: float = GRIPPER_OPEN_WIDTH

    def validate(self) -> None:
        for name in (
            "stiffness",
            "damping",
            "rot_stiffness",
            "rot_damping",
            "max_force",
            "max_torque",
            "update_period",
            "initial_gripper_width",
        ):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"operator parameter {name} must be finite and >= 0, got {v!r}")
        if self.update_period <= 0:
            raise ValueError("operator update_period must be > 0")


def pose_vector(pose) -> np.ndarray:
    """A ``RigidTransform`` or 7-vector as a validated ``[p (3), q wxyz (4)]`` array."""
    if isinstance(pose, RigidTransform):
        return np.concatenate([pose.translation(), pose.rotation().ToQuaternion().wxyz()])
    v = np.asarray(pose, dtype=float)
    if v.shape != (7,) or not np.isfinite(v).all():
        raise ValueError(
            f"a pose must be a RigidTransform or 7 finite numbers [p, q_wxyz]; got {pose!r}"
        )
    n = np.linalg.norm(v[3:])
    if abs(n - 1.0) > UNIT_NORM_TOLERANCE:  # within it, normalised (as Poses does)
        raise ValueError(
            f"the pose quaternion {v[3:]} has norm {n:.9g}, not 1 within {UNIT_NORM_TOLERANCE:g}"
        )
    out = v.copy()
    out[3:] /= n
    return out
