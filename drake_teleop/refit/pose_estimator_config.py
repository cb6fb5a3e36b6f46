"""Settings of the :class:`~drake_teleop.refit.pose_estimator.ObjectPoseEstimator`."""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads real annotations.
import math
from dataclasses import dataclass


@dataclass
class ObjectPoseEstimatorConfig:
    """A camera-like pose estimate: its rate, latency and noise.

    Attributes:
        rate_hz: samples per second (a camera pipeline's frame rate).
        latency_s: time from a sample to its estimate being published.
        position_noise_m: standard deviation of the position error, per axis.
        angle_noise_deg: standard deviation of each component of the rotation vector of
            the orientation error (a rotation by that vector, applied in the world frame).
        seed: seeds the noise; sample ``k`` draws from ``(seed, k)``, so a run is the same
            for a seed and two contexts are independent of each other's history.
    """

    rate_hz: float = 30.0
    latency_s: float = 0.05
    position_noise_m: float = 0.001
    angle_noise_deg: float = 0.5
    seed: int = 0

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first bad field."""
        checks = (
            ("rate_hz", self.rate_hz, False),
            ("latency_s", self.latency_s, True),
            ("position_noise_m", self.position_noise_m, True),
            ("angle_noise_deg", self.angle_noise_deg, True),
        )
        for name, v, zero_ok in checks:
            ok = isinstance(v, int | float) and math.isfinite(v) and (v >= 0 if zero_ok else v > 0)
            if not ok:
                raise ValueError(
                    f"ObjectPoseEstimatorConfig.{name} must be {'>=' if zero_ok else '>'} 0, "
                    f"got {v!r}"
                )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(
                f"ObjectPoseEstimatorConfig.seed must be an integer >= 0, got {self.seed!r}"
            )

    def to_dict(self) -> dict:
        return {
            "rate_hz": self.rate_hz,
            "latency_s": self.latency_s,
            "position_noise_m": self.position_noise_m,
            "angle_noise_deg": self.angle_noise_deg,
            "seed": self.seed,
        }
