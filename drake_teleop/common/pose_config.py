"""``PoseConfig``: the one pose type of every YAML config (scenes, sides, robots)."""

# No `from __future__ import annotations`: yaml_load_typed reads real annotations.
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw


@dataclass
class PoseConfig:
    """A pose: position ``xyz`` (m) and roll-pitch-yaw ``rpy_deg`` (degrees, Drake's
    ``RollPitchYaw`` convention)."""

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def transform(self) -> RigidTransform:
        """The pose as a ``RigidTransform``.

        Raises:
            ValueError: wrong lengths or non-finite values.
        """
        xyz = np.asarray(self.xyz, dtype=float)
        rpy = np.asarray(self.rpy_deg, dtype=float)
        if xyz.shape != (3,) or rpy.shape != (3,) or not np.isfinite(np.r_[xyz, rpy]).all():
            raise ValueError(
                f"a pose needs 3 finite xyz and 3 finite rpy_deg values; got "
                f"xyz={self.xyz}, rpy_deg={self.rpy_deg}"
            )
        return RigidTransform(RollPitchYaw(np.deg2rad(rpy)), xyz)


__all__ = ["PoseConfig"]
