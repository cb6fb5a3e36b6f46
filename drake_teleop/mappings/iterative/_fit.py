"""Algorithm 1's driver for :meth:`IterativeMapping.fit
<drake_teleop.mappings.iterative.mapping.IterativeMapping.fit>`: the settings' checks, the
``rho2`` search interval, and the loop that grows the layer table chunk by chunk through
the compiled fit (``_fit_kernels``) under a progress bar."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from drake_teleop.mappings.iterative import _fit_kernels as fit_kern
from drake_teleop.mappings.iterative import _kernels as kern
from drake_teleop.mappings.poses import (
    MappingInputError,
    Poses,
)

#: Default cap on the number of layers (one translation and/or one rotation each).
DEFAULT_MAX_KERNELS = 20000
#: Default number of layers without a better score after which a fit gives up.
DEFAULT_PATIENCE = 1000

# rho_2 is searched over log(rho_2) in [log(RHO2_LO_FACTOR / L), log(RHO2_HI_FACTOR / d)],
# L the diagonal of the fitted local points' bounding box, d their smallest non-zero distance.
RHO2_LO_FACTOR = 1e-2
RHO2_HI_FACTOR = 3.0


def _check_param(name: str, value, lo: float, hi: float, *, lo_open=True, hi_open=False):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise MappingInputError(f"{name} must be a number, got {value!r}") from None
    ok = math.isfinite(x) and (x > lo if lo_open else x >= lo) and (x < hi if hi_open else x <= hi)
    if not ok:
        raise MappingInputError(
            f"{name} must lie in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
            f"; got {value!r}"
        )
    return x


def _check_count(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise MappingInputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _rho2_interval(p: np.ndarray) -> tuple[float, float]:
    # check_fit_data merged the points closer than MERGE_DISTANCE, so d >= MERGE_DISTANCE
    # bounds the narrowest rotation kernel: no kernel far narrower than any workspace
    # feature, with angular velocities of order 1/d.
    u = np.unique(p, axis=0)
    if len(u) < 2:
        return RHO2_LO_FACTOR, RHO2_HI_FACTOR  # one distinct point: any width fits it
    dist, _ = cKDTree(u).query(u, k=2)
    d_min = float(dist[:, 1].min())
    # The bounding-box diagonal bounds the diameter within a factor sqrt(D), in O(N).
    diameter = float(np.linalg.norm(u.max(0) - u.min(0)))
    return RHO2_LO_FACTOR / diameter, RHO2_HI_FACTOR / d_min


@dataclass
class FitLayers:
    """What :func:`fit_layers` ran and found (the checked settings included)."""

    table: np.ndarray
    kernels: int
    tried: int
    stats: np.ndarray
    evals: int
    train_time: float
    rho2_interval: tuple[float, float]
    mu: float
    beta1: float
    beta2: float
    tol_p: float
    tol_q: float
    max_kernels: int
    patience: int


def fit_layers(
    local: Poses,
    remote: Poses,
    *,
    mu,
    beta_position,
    beta_orientation,
    position_tolerance,
    orientation_tolerance,
    max_kernels,
    progress,
    patience,
) -> FitLayers:
    """Check the settings (one-line :class:`MappingInputError`), then run Algorithm 1 on
    ``local`` and ``remote`` (as :func:`~drake_teleop.mappings.poses.check_fit_data`
    returned them) and return the layer table cut back to the best layer count where it
    did not converge."""
    mu = _check_param("mu", mu, 0.0, 1.0, hi_open=True)
    beta1 = _check_param("beta_position", beta_position, 0.0, 1.0)
    beta2 = _check_param("beta_orientation", beta_orientation, 0.0, 1.0)
    tol_p = _check_param("position_tolerance", position_tolerance, 0.0, math.inf)
    tol_q = _check_param("orientation_tolerance", orientation_tolerance, 0.0, math.inf)
    max_kernels = _check_count("max_kernels", max_kernels)
    patience = 0 if patience is None else _check_count("patience", patience)
    t0 = time.perf_counter()
    D = local.dim
    Zx = np.array(local.positions, dtype=np.float64, order="C")
    Zq = np.array(local.quaternions, dtype=np.float64, order="C")
    Bx = np.array(remote.positions, dtype=np.float64, order="C")
    Bq = np.array(remote.quaternions, dtype=np.float64, order="C")
    Wq = np.array(local.orientation_weights, dtype=np.float64, order="C")
    rho2_lo, rho2_hi = _rho2_interval(Zx)
    # Grown in chunks so that a generous cap costs no memory up front.
    L = np.zeros((min(max_kernels, 1024), kern.layer_columns(D)))
    stats = np.array([0.0, 0.0, 0.0, np.inf, -1.0, 0.0])
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=max_kernels, desc="iterative fit", unit="kernel")
    K = 0
    evals = 0
    chunk = 256 if progress else 1024
    while K < max_kernels:
        stop = min(K + chunk, max_kernels)
        if stop > L.shape[0]:
            grown = min(max(2 * L.shape[0], stop), max_kernels)
            L = np.vstack([L, np.zeros((grown - L.shape[0], L.shape[1]))])
        new_K = int(
            fit_kern.fit_layers(
                Zx,
                Zq,
                Bx,
                Bq,
                Wq,
                L,
                K,
                stop,
                mu,
                beta1,
                beta2,
                tol_p,
                tol_q,
                math.log(rho2_lo),
                math.log(rho2_hi),
                patience,
                stats,
            )
        )
        evals += int(stats[2])
        if bar is not None:
            bar.update(new_K - K)
            bar.set_postfix(position_m=f"{stats[0]:.2e}", angle_rad=f"{stats[1]:.2e}")
        done = new_K < stop
        K = new_K
        if done:
            break
    if bar is not None:
        # A fit that stops before the cap ends its bar full, at the layers it tried.
        bar.total = bar.n
        bar.refresh()
        bar.close()
    tried = K
    converged = bool(stats[0] <= tol_p and stats[1] <= tol_q)
    if not converged:
        K = int(stats[4])
    L = L[:K]
    train_time = time.perf_counter() - t0
    return FitLayers(
        L,
        K,
        tried,
        stats,
        evals,
        train_time,
        (rho2_lo, rho2_hi),
        mu,
        beta1,
        beta2,
        tol_p,
        tol_q,
        max_kernels,
        patience,
    )
