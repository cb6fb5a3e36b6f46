"""The iterative mapping of the paper's Section IV: fast diffeomorphic matching (Perrin and
Schlehuber-Caissier 2016) extended to orientation (Algorithm 1)."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from drake_teleop.mappings.base import (
    FitReport,
    Mapping,
    mapping_errors,
    register_mapping,
)
from drake_teleop.mappings.iterative import _kernels as kern
from drake_teleop.mappings.iterative._fit import (
    DEFAULT_MAX_KERNELS,
    DEFAULT_PATIENCE,
    fit_layers,
)
from drake_teleop.mappings.poses import (
    MappingInputError,
    Poses,
    check_fit_data,
    weighted_orientation_error,
)

# Placeholder for the compiled pose loops when no orientation is applied.
_NO_QUATERNIONS = np.zeros((0, 4))


def _c(a: np.ndarray) -> np.ndarray:
    """A C-contiguous, writable float64 array: numba compiles one specialisation per array
    layout and per read-only flag, so every call must pass the same kind (Poses hold
    read-only arrays)."""
    if a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


@register_mapping
class IterativeMapping(Mapping):
    """A composition of locally weighted rotations and translations (paper Section IV).

    With ``z_0 = x`` and ``K`` layers,

        z_j = z_{j-1} + exp(-rho1_j^2 ||z_{j-1} - c1_j||^2) v1_j,     phi_x(x) = z_K,
        g(x) = prod_{j = K..1} v2_j ** exp(-rho2_j^2 ||z_{j-1} - c2_j||^2),

    (latest factor on the left), ``q' = g(x) * q``. Each translation satisfies the paper's
    bound ``rho1_j < mu * e^(1/2) / (sqrt(2) ||v1_j||)``, so every layer, and hence
    ``phi_x``, is a diffeomorphism (``det J > 0`` everywhere).

    Far from every fitted point all kernels vanish, so the mapping tends to the identity:
    positions and orientations pass through unchanged and velocities map one to one. Only
    the neighbourhood of the objects (a few kernel widths ``1/rho``) is distorted.

    Backward mapping inverts the translations in reverse order, each along its direction
    ``v1_j`` by a safeguarded Newton solve of one scalar equation; the Jacobian ``J`` and the
    angular-velocity map ``W`` are exact (chain rule through every layer). The evaluation
    loops are compiled with numba (cached on disk after the first run).

    Use :meth:`fit` to build one; the constructor takes already fitted layer parameters.

    Args:
        c1: ``(K, D)`` translation centres.
        v1: ``(K, D)`` translation directions (a zero row: that layer has no translation).
        rho1: ``(K,)`` translation kernel widths (0 where there is no translation).
        c2: ``(K, D)`` rotation centres.
        r2: ``(K, 3)`` ``log v2_j`` (half the rotation angle times the axis; zero row: no
            rotation). In 2D only the z part may be non-zero.
        rho2: ``(K,)`` rotation kernel widths.
        config: fit settings kept for reference (saved with the mapping).
        fit_report: how the fit went.
    """

    kind = "iterative"

    def __init__(
        self,
        c1,
        v1,
        rho1,
        c2,
        r2,
        rho2,
        *,
        config: dict[str, Any] | None = None,
        fit_report: FitReport | None = None,
    ):
        arrays = {"c1": c1, "v1": v1, "rho1": rho1, "c2": c2, "r2": r2, "rho2": rho2}
        a = {}
        for name, value in arrays.items():
            try:
                a[name] = np.ascontiguousarray(value, dtype=np.float64)
            except (TypeError, ValueError) as e:
                raise MappingInputError(f"{name} is not a numeric array: {e}") from e
        c1 = a["c1"]
        if c1.ndim != 2 or c1.shape[1] not in (2, 3):
            raise MappingInputError(f"c1 must have shape (K, D) with D in {{2, 3}}; got {c1.shape}")
        K, D = c1.shape
        want = {"c1": (K, D), "v1": (K, D), "rho1": (K,), "c2": (K, D), "r2": (K, 3), "rho2": (K,)}
        for name, shape in want.items():
            if a[name].shape != shape:
                raise MappingInputError(
                    f"{name} must have shape {shape} (K = {K} layers, D = {D}); got {a[name].shape}"
                )
            if not np.isfinite(a[name]).all():
                raise MappingInputError(f"{name} contains a non-finite value")
        v1, rho1, r2, rho2 = a["v1"], a["rho1"], a["r2"], a["rho2"]
        vn = np.linalg.norm(v1, axis=1)
        has_t = vn > 0.0
        if (rho1 < 0).any() or (rho1[~has_t] != 0).any() or (rho1[has_t] <= 0).any():
            raise MappingInputError("rho1 must be > 0 where v1 is non-zero and 0 elsewhere")
        # The diffeomorphism condition of every translation layer, needed by the inverse.
        bound = np.sqrt(np.e / 2.0) / np.where(has_t, vn, 1.0)
        bad = np.flatnonzero(has_t & (rho1 >= bound))
        if bad.size:
            j = int(bad[0])
            raise MappingInputError(
                f"layer {j}: rho1 = {rho1[j]:.6g} breaks the diffeomorphism bound "
                f"rho1 < e^(1/2) / (sqrt(2) ||v1||) = {bound[j]:.6g}"
            )
        rn = np.linalg.norm(r2, axis=1)
        if (rn >= np.pi / 2).any():
            raise MappingInputError("every ||r2|| = ||log v2|| must be below pi/2")
        has_r = rn > 0.0
        if (rho2 < 0).any() or (rho2[has_r] <= 0).any():
            raise MappingInputError("rho2 must be > 0 where r2 is non-zero")
        if D == 2 and np.abs(r2[:, :2]).max(initial=0.0) > 0.0:
            raise MappingInputError("a 2D mapping rotates about z only: r2[:, :2] must be 0")
        super().__init__(D, fit_report)
        self._c1, self._v1, self._rho1 = c1, v1, rho1
        self._c2, self._r2, self._rho2 = a["c2"], r2, np.where(has_r, rho2, 0.0)
        self._settings = dict(config or {})
        L = np.zeros((K, kern.layer_columns(D)))
        L[:, :D] = c1
        L[:, D : 2 * D] = v1
        L[:, 2 * D] = rho1**2
        L[:, 2 * D + 1 : 3 * D + 1] = a["c2"]
        L[:, 3 * D + 1 : 3 * D + 4] = r2
        L[:, 3 * D + 4] = rn
        L[:, 3 * D + 5] = np.where(has_r, rho2, 0.0) ** 2
        self._L = L

    # ----------------------------------------------------------------- fitting
    @classmethod
    def fit(
        cls,
        local: Poses,
        remote: Poses,
        mu: float = 0.6,
        beta_position: float = 0.95,
        beta_orientation: float = 0.9,
        position_tolerance: float = 1e-3,
        orientation_tolerance: float = 0.025,
        max_kernels: int = DEFAULT_MAX_KERNELS,
        progress: bool = False,
        patience: int | None = DEFAULT_PATIENCE,
    ) -> IterativeMapping:
        """Algorithm 1 of the paper: add layers until both mean errors meet their tolerance.

        Each iteration takes the worst point in position (``m``) and in orientation
        (``n``), centres a translation at ``z_m`` with direction
        ``v1 = beta_position (x'_m - z_m)`` and a rotation at ``z_n`` with direction
        ``v2 = (q'_n * conj(qhat_n)) ** beta_orientation``, and picks each width by a
        bounded scalar (Brent) minimisation of the mean error: ``rho1`` on
        ``(0, mu * rho_max(v1))`` and ``rho2`` over ``log rho2`` in
        ``[log(0.01 / L), log(3 / d)]`` (``L``: bounding-box diagonal of the local points,
        ``d``: their smallest non-zero distance), i.e. from a kernel flat over the whole
        data to one that reaches the nearest other point with weight ``e^-9`` (Brent finds a
        local minimum; where the narrowest width is clearly better, it is taken). Once one
        error is within its tolerance, that kind of kernel is no longer added.

        The greedy steps need not lower the errors: where points closer than the kernel
        width allowed by the bound on ``rho1`` need unrelated displacements, the method
        cannot fit them and the errors grow. If the fit stops without converging (at
        ``max_kernels``, or after ``patience`` layers without a better score
        ``max(mean_p / position_tolerance, mean_q / orientation_tolerance)``), the mapping
        is cut back to the layer count with the best score, which may be zero layers (the
        identity).

        Points with orientation weight 0 (via-points, ``Poses.orientation_weights``) get
        translations only: the orientation mean and the choice of ``n`` weigh each point's
        angle error by its weight, so they never centre a rotation.

        Args:
            local, remote: corresponding poses (``x_i, q_i`` and ``x'_i, q'_i``).
            mu: in (0, 1); fraction of the diffeomorphism bound on ``rho1``.
            beta_position, beta_orientation: in (0, 1]; step fractions toward the target.
            position_tolerance: mean position error to reach, metres.
            orientation_tolerance: mean full rotation angle error to reach, radians.
            max_kernels: cap on the number of layers.
            progress: show a tqdm progress bar.
            patience: stop after this many layers without a better score; ``None``
                never stops early.

        Returns:
            The fitted mapping; ``fit_report.kernels`` is its number of layers, and
            ``fit_report.iterations`` the number of layers tried.

        Raises:
            MappingInputError: bad settings or fit data (see ``check_fit_data``: local
                points closer than ``MERGE_DISTANCE`` (1 um) are one point, refused only
                when their remote targets differ).

        Warns:
            UserWarning: the fit stopped before reaching both tolerances
                (``converged=False``); the message gives the errors achieved.
        """
        data = check_fit_data(local, remote)
        local, remote = data.local, data.remote
        fit = fit_layers(
            local,
            remote,
            mu=mu,
            beta_position=beta_position,
            beta_orientation=beta_orientation,
            position_tolerance=position_tolerance,
            orientation_tolerance=orientation_tolerance,
            max_kernels=max_kernels,
            progress=progress,
            patience=patience,
        )
        D, L, K = local.dim, fit.table, fit.kernels
        c1, v1 = L[:, :D], L[:, D : 2 * D]
        rho1 = np.sqrt(L[:, 2 * D])
        c2, r2 = L[:, 2 * D + 1 : 3 * D + 1], L[:, 3 * D + 1 : 3 * D + 4]
        rho2 = np.sqrt(L[:, 3 * D + 5])
        config = {
            "mu": fit.mu,
            "beta_position": fit.beta1,
            "beta_orientation": fit.beta2,
            "position_tolerance": fit.tol_p,
            "orientation_tolerance": fit.tol_q,
            "max_kernels": fit.max_kernels,
            "patience": fit.patience or None,
            "rho2_interval": list(fit.rho2_interval),
        }
        m = cls(c1, v1, rho1, c2, r2, rho2, config=config)
        ep, eq = mapping_errors(m, local, remote)
        eq_mean, eq_max = weighted_orientation_error(eq, local.orientation_weights)
        converged = bool(ep.mean() <= fit.tol_p and eq_mean <= fit.tol_q)
        stagnated = bool(fit.stats[5])
        m._fit_report = FitReport(
            position_error_m=float(ep.mean()),
            orientation_error_rad=eq_mean,
            train_time_s=fit.train_time,
            converged=converged,
            kernels=K,
            iterations=fit.tried,
            max_position_error_m=float(ep.max()),
            max_orientation_error_rad=eq_max,
            merged_points=data.merged,
            extra={
                "translations": int(np.count_nonzero(rho1)),
                "rotations": int(np.count_nonzero(rho2)),
                "objective_evaluations": fit.evals,
                "stopped": "converged"
                if converged
                else ("no progress" if stagnated else "max_kernels"),
            },
        )
        if not converged:
            why = (
                f"made no progress for patience={fit.patience} layers"
                if stagnated
                else f"reached max_kernels={fit.max_kernels}"
            )
            warnings.warn(
                f"IterativeMapping.fit {why} before reaching the tolerances; kept the best "
                f"{K} of {fit.tried} layers: mean position error {ep.mean():.3g} m (tolerance "
                f"{fit.tol_p:g}), mean rotation angle error {eq_mean:.3g} rad (tolerance "
                f"{fit.tol_q:g})",
                stacklevel=2,
            )
        return m

    # ----------------------------------------------------------------- evaluation
    @property
    def num_kernels(self) -> int:
        """Number of layers ``K``."""
        return self._L.shape[0]

    def _pose(self, p):
        return kern.pose(self._L, _c(p), _NO_QUATERNIONS, False)

    def _inverse_pose(self, p2):
        return kern.inverse_pose(self._L, _c(p2), _NO_QUATERNIONS, False)

    def _forward_pose(self, p, q):
        return kern.pose(self._L, _c(p), _c(q), True)

    def _backward_pose(self, p2, q2):
        return kern.inverse_pose(self._L, _c(p2), _c(q2), True)

    def _derivatives(self, p):
        return kern.derivatives(self._L, _c(p))

    def _forward_velocity(self, p, v, w):
        return kern.forward_velocity(self._L, _c(p), _c(v), _c(w))

    def _backward_velocity(self, p2, v2, w2):
        return kern.backward_velocity(self._L, _c(p2), _c(v2), _c(w2))

    # ----------------------------------------------------------------- files
    def _arrays(self):
        return {
            "c1": self._c1,
            "v1": self._v1,
            "rho1": self._rho1,
            "c2": self._c2,
            "r2": self._r2,
            "rho2": self._rho2,
        }

    def _config(self):
        return self._settings

    @classmethod
    def _from_saved(cls, dim, config, arrays, fit_report):
        names = ("c1", "v1", "rho1", "c2", "r2", "rho2")
        missing = [n for n in names if n not in arrays]
        if missing:
            raise MappingInputError(f"iterative mapping file lacks arrays {missing}")
        for n in names:
            if arrays[n].dtype.kind not in "fiu":
                raise MappingInputError(f"array {n} has non-numeric dtype {arrays[n].dtype}")
        c1 = arrays["c1"]
        if c1.ndim != 2 or c1.shape[1] != dim:
            raise MappingInputError(f"c1 has shape {c1.shape}; expected (K, {dim})")
        return cls(*(arrays[n] for n in names), config=config, fit_report=fit_report)
