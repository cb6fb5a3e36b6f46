"""What the camera operator sees: a gripper's offset from its target, with a look's error.

The perception model of :class:`~.camera_operator.CameraOperator`. Each look perceives
the watched gripper's pose relative to a target with a fresh random error: along the
camera's line of sight (depth, poorly judged in monoscopic video), across it (lateral)
and in angle. The error of look ``k`` is drawn from a generator seeded by
``[seed, k]``, so a run is repeatable and the looks are independent.
"""

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RigidTransform, RotationMatrix

from drake_teleop.operators.camera_config import CameraOperatorParams


class CameraPerception:
    """The looks' errors (stds times ``error_scale``, see :class:`CameraOperatorParams`).

    Attributes:
        look_delay: time from the end of a movement to its look (s): the video's
            latency plus the operator's reaction time.

    Args:
        camera: perception parameters (validated).
        seed: seed of the perception noise.
    """

    def __init__(self, camera: CameraOperatorParams, seed: int):
        self._seed = int(seed)
        los = np.asarray(camera.look_at_xyz, float) - np.asarray(camera.camera_xyz, float)
        z = los / np.linalg.norm(los)
        x = np.cross([0.0, 0.0, 1.0], z)
        if np.linalg.norm(x) < 1e-6:
            x = np.array([1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        self._R_WC = np.column_stack([x, np.cross(z, x), z])  # columns: lateral, lateral, depth
        s = camera.error_scale
        self._std_p = s * np.array([camera.lateral_std_m, camera.lateral_std_m, camera.depth_std_m])
        self._std_a = s * np.deg2rad(camera.angle_std_deg)
        self.look_delay = camera.latency_s + camera.reaction_s

    def noise(self, look: int) -> tuple[np.ndarray, np.ndarray]:
        """Look ``look``'s error: position (watched world, m) and rotation vector (rad)."""
        rng = np.random.default_rng([self._seed, int(look)])
        dp = self._R_WC @ (rng.standard_normal(3) * self._std_p)
        return dp, rng.standard_normal(3) * self._std_a

    def offset(
        self, gripper_pose, target: RigidTransform, look: int
    ) -> tuple[np.ndarray, RotationMatrix, float]:
        """The gripper-to-target offset as look ``look`` perceives it.

        Args:
            gripper_pose: the watched gripper's (delayed) pose ``[p, q wxyz]``.
            target: where it should be.
            look: the look's index (seeds its error).

        Returns:
            ``(p_err, R_err, angle)``: the perceived translation still to go, rotation
            still to go (``R_target * R_gripper^-1``, world frame) and that rotation's
            angle (rad).
        """
        E = pose_of(gripper_pose)
        dp, dr = self.noise(look)
        err_p = target.translation() - E.translation() + dp
        R_err = target.rotation().multiply(E.rotation().inverse())
        R_err = RotationMatrix(_rotvec_matrix(dr)).multiply(R_err)
        angle = float(np.arccos(np.clip((np.trace(R_err.matrix()) - 1.0) / 2.0, -1.0, 1.0)))
        return err_p, R_err, angle

    def valve_angle(self, angle: float, look: int) -> float:
        """A valve at ``angle`` (rad) as look ``look`` perceives it."""
        _, dr = self.noise(look)
        return angle + dr[0]


def pose_of(v) -> RigidTransform:
    """The pose ``[p, q wxyz]`` (the quaternion normalized) as a ``RigidTransform``."""
    q = np.asarray(v[3:7], dtype=float)
    return RigidTransform(
        RotationMatrix(Quaternion(q / np.linalg.norm(q)).rotation()), np.asarray(v[:3])
    )


def _rotvec_matrix(r) -> np.ndarray:
    n = float(np.linalg.norm(r))
    if n < 1e-12:
        return np.eye(3)
    return AngleAxis(n, np.asarray(r) / n).rotation()


__all__ = ["CameraPerception", "pose_of"]
