"""Parameters of the camera-watching operator (:mod:`.camera_operator`)."""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
import math
from dataclasses import dataclass, field


@dataclass
class CameraOperatorParams:
    """How the camera operator perceives and moves.

    The perception errors are ASSUMPTIONS, not measured values: the studies of
    teleoperation through monoscopic video we found (Drascic 1991, "Skill acquisition and
    task performance in teleoperation using monoscopic and stereoscopic video remote
    viewing", Proc. HFS 35th Annual Meeting) report that monoscopic video slows
    positioning and raises error rates because depth along the line of sight is poorly
    judged, but give no pose-error standard deviations we could take. So the depth error
    is set several times the lateral one; ``drake-teleop`` reports a sensitivity sweep
    over a common scale of all three.

    Attributes:
        latency_s: video latency (s) when watching the remote side (direct baseline).
        depth_std_m: std of the perceived gripper-to-target offset along the camera's line
            of sight (m), drawn afresh at every look.
        lateral_std_m: std across the line of sight (m), each of the two axes.
        angle_std_deg: std of the perceived relative rotation (deg), each axis.
        error_scale: common factor on the three stds (the sensitivity sweep's variable).
        local_view_error_scale: with a learned mapping the operator looks at the local
            valves directly (no video, no latency, two eyes at arm's length): factor on the
            stds for that view (an assumption too).
        reaction_s: time from seeing the result of a movement to judging it (s).
        correction_s: duration of a corrective sub-movement (s, at speed 1).
        max_corrections: corrective sub-movements per step before moving on anyway.
        max_retries: re-grasps per valve after a grasp that missed the bar.
        miss_width_m: a closed gripper narrower than this holds nothing (the bar is 25 mm).
        turn_tolerance_deg: the valve "looks turned" within this of its mark.
        camera_xyz: camera position in the watched world (m).
        look_at_xyz: the point it looks at (m); the line of sight is the depth axis.
        seed: seed of the perception noise (combined with the trial's).
    """

    latency_s: float = 0.15
    depth_std_m: float = 0.010
    lateral_std_m: float = 0.003
    angle_std_deg: float = 3.0
    error_scale: float = 1.0
    local_view_error_scale: float = 0.3
    reaction_s: float = 0.3
    correction_s: float = 0.6
    max_corrections: int = 8
    max_retries: int = 3
    miss_width_m: float = 0.015
    turn_tolerance_deg: float = 4.0
    camera_xyz: list[float] = field(default_factory=lambda: [1.5, 0.0, 0.6])
    look_at_xyz: list[float] = field(default_factory=lambda: [0.55, 0.0, 0.3])
    seed: int = 0

    def validate(self) -> None:
        """Raises ``ValueError`` naming the first bad parameter."""
        for name in (
            "latency_s",
            "depth_std_m",
            "lateral_std_m",
            "angle_std_deg",
            "error_scale",
            "local_view_error_scale",
            "reaction_s",
            "correction_s",
            "miss_width_m",
            "turn_tolerance_deg",
        ):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise ValueError(f"camera operator {name} must be finite and >= 0, got {v!r}")
        if self.correction_s <= 0:
            raise ValueError("camera operator correction_s must be > 0")
        for name in ("max_corrections", "max_retries"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"camera operator {name} must be an integer >= 0, got {v!r}")
        for name in ("camera_xyz", "look_at_xyz"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(c) for c in v):
                raise ValueError(f"camera operator {name} must be 3 finite numbers, got {v!r}")
        d = [a - b for a, b in zip(self.look_at_xyz, self.camera_xyz, strict=True)]
        if math.sqrt(sum(c * c for c in d)) < 1e-6:
            raise ValueError("camera operator camera_xyz and look_at_xyz must differ")


__all__ = ["CameraOperatorParams"]
