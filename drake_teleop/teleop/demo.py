"""A free-space demo script for the bilateral diagram (benchmarks, examples)."""

from pydrake.math import RigidTransform, RollPitchYaw

from drake_teleop.operators.scripted_config import (
    GRIPPER_OPEN_WIDTH,
    Waypoint,
)
from drake_teleop.teleop.bilateral_config import BilateralTeleopConfig
from drake_teleop.world.world import ee_pose


def demo_script(
    config: BilateralTeleopConfig, *, size: float = 0.12, cycles: int = 1, segment_s: float = 1.2
) -> list[Waypoint]:
    """A script that moves the local hand around a tilted square and back, turning the
    wrist and opening/closing the gripper: free-space motion for benchmarks and demos.

    Args:
        config: for the local robot's start pose.
        size: half the square's edge (m).
        cycles: how many times round.
        segment_s: duration of each move.
    """
    X0 = ee_pose(config.local)
    corners = [(size, size, 0.0), (size, -size, 0.05), (-size, -size, 0.0), (-size, size, -0.05)]
    script = []
    for c in range(cycles):
        for k, (dx, dy, dz) in enumerate(corners):
            R = X0.rotation().multiply(RollPitchYaw(0.0, 0.0, 0.5 * (-1) ** k).ToRotationMatrix())
            X = RigidTransform(R, X0.translation() + [dx, dy, dz])
            script.append(
                Waypoint(
                    X,
                    duration_s=segment_s,
                    gripper_width=0.02 if (k + c) % 2 else GRIPPER_OPEN_WIDTH,
                    position_tolerance=0.02,
                    angle_tolerance=0.15,
                    timeout_s=1.0,
                )
            )
    script.append(
        Waypoint(
            X0,
            duration_s=segment_s,
            gripper_width=GRIPPER_OPEN_WIDTH,
            position_tolerance=0.02,
            angle_tolerance=0.15,
            timeout_s=1.0,
        )
    )
    return script


__all__ = ["demo_script"]
