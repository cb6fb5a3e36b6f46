"""The paper's baseline: one fixed rigid transform between the two workspaces."""

from __future__ import annotations

import time

import numpy as np

from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.base import (
    FitReport,
    Mapping,
    mapping_errors,
    register_mapping,
)
from drake_teleop.mappings.poses import (
    MappingInputError,
    Poses,
    check_fit_data,
)


@register_mapping
class DirectMapping(Mapping):
    """``x' = R x + t``, ``q' = q_R * q``: the direct position mapping of the paper.

    Args:
        rotation: a unit quaternion ``[w, x, y, z]``, a ``(D, D)`` rotation matrix, or (2D
            only) a yaw angle in radians. In 2D it must be a rotation about z.
        translation: ``(D,)`` offset; its length sets D.
    """

    kind = "direct"

    def __init__(self, rotation, translation, *, fit_report: FitReport | None = None):
        t = np.asarray(translation, dtype=float)
        if t.shape not in ((2,), (3,)) or not np.isfinite(t).all():
            raise MappingInputError(f"translation must be a finite 2- or 3-vector; got {t!r}")
        dim = t.shape[0]
        r = np.asarray(rotation, dtype=float)
        if not np.isfinite(r).all():
            raise MappingInputError("rotation contains a non-finite value")
        if r.shape == () and dim == 2:
            q = quat.from_yaw(float(r))
        elif r.shape == (4,):
            n = np.linalg.norm(r)
            if abs(n - 1.0) > 1e-6:
                raise MappingInputError(f"rotation quaternion has norm {n:.9g}, not 1")
            q = r / n
        elif r.shape == (dim, dim):
            R3 = np.eye(3)
            R3[:dim, :dim] = r
            if np.abs(R3 @ R3.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R3) < 0:
                raise MappingInputError("rotation matrix is not a proper rotation")
            q = quat.from_matrix(R3)
        else:
            raise MappingInputError(
                f"rotation must be a quaternion (4,), a ({dim}, {dim}) "
                f"matrix{' or a yaw angle' if dim == 2 else ''}; got shape "
                f"{r.shape}"
            )
        if dim == 2 and np.abs(q[1:3]).max() > 1e-6:
            raise MappingInputError("a 2D direct mapping needs a rotation about z")
        super().__init__(dim, fit_report)
        self.q_R = quat.canonical(q)
        self.R = quat.to_matrix(self.q_R)[:dim, :dim]
        self.t = t
        # Constant maps as matrices: a single-pose call is then a few small matmuls
        # instead of the batched quaternion algebra (4x faster in the 100 Hz loop).
        self._R3 = quat.to_matrix(self.q_R)
        w, x, y, z = self.q_R
        # q_R * q == L @ q; conj(q_R) * q == L.T @ q for a unit q_R.
        self._L = np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])

    @classmethod
    def identity(cls, dim: int = 3) -> DirectMapping:
        """The identity mapping in ``dim`` dimensions."""
        return cls(quat.IDENTITY, np.zeros(dim))

    @classmethod
    def fit(cls, local: Poses, remote: Poses) -> DirectMapping:
        """Least-squares rigid transform of positions (Kabsch), orientation from its rotation."""
        data = check_fit_data(local, remote)
        local, remote = data.local, data.remote
        t0 = time.perf_counter()
        a, b = local.positions, remote.positions
        ca, cb = a.mean(0), b.mean(0)
        U, _, Vt = np.linalg.svd((a - ca).T @ (b - cb))
        d = np.sign(np.linalg.det(Vt.T @ U.T))
        S = np.eye(local.dim)
        S[-1, -1] = d
        R = Vt.T @ S @ U.T
        m = cls(R, cb - R @ ca)
        ep, eq = mapping_errors(m, local, remote)
        m._fit_report = FitReport(
            float(ep.mean()),
            float(eq.mean()),
            time.perf_counter() - t0,
            converged=True,
            max_position_error_m=float(ep.max()),
            max_orientation_error_rad=float(eq.max()),
            merged_points=data.merged,
        )
        return m

    def _pose(self, p):
        return p @ self.R.T + self.t, np.broadcast_to(self.q_R, (len(p), 4))

    def _inverse_pose(self, p2):
        return (p2 - self.t) @ self.R, np.broadcast_to(self.q_R, (len(p2), 4))

    def _derivatives(self, p):
        m = len(p)
        p2, g = self._pose(p)
        return (
            p2,
            g,
            np.broadcast_to(self.R, (m, self._dim, self._dim)),
            np.zeros((m, 3, self._dim)),
        )

    def _forward_pose(self, p, q):
        return p @ self.R.T + self.t, q @ self._L.T

    def _backward_pose(self, p2, q2):
        return (p2 - self.t) @ self.R, q2 @ self._L

    def _forward_velocity(self, p, v, w):
        return v @ self.R.T, w @ self._R3.T

    def _backward_velocity(self, p2, v2, w2):
        return v2 @ self.R, w2 @ self._R3

    def _arrays(self):
        return {"q_R": self.q_R, "t": self.t}

    def _config(self):
        return {}

    @classmethod
    def _from_saved(cls, dim, config, arrays, fit_report):
        t = arrays["t"]
        if t.shape != (dim,):
            raise MappingInputError(f"translation has shape {t.shape}, expected ({dim},)")
        return cls(arrays["q_R"], t, fit_report=fit_report)
