"""The flow's maths shared by evaluation (``mapping.py``) and training (``_train.py``).

``_flow`` and ``_mlp`` are written once over an array module ``xp`` (NumPy for inference,
torch for training). Kept apart so that neither of the two modules imports the other's
internals: ``mapping.py`` imports training lazily, training imports only this module.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from drake_teleop.mappings.base import (
    FitReport,
    mapping_errors,
)
from drake_teleop.mappings.poses import weighted_orientation_error

#: Bound of the log-scale of each coupling layer: ``exp(s)`` stays in ``[e^-2, e^2]``.
DEFAULT_SCALE_BOUND = 2.0
_EPS = 1e-12


# --------------------------------------------------------------------------------------
# Network evaluation shared by NumPy (inference) and torch (training): ``xp`` is the module.
# --------------------------------------------------------------------------------------
def _mlp(xp, layers, x, tangent=None):
    """tanh MLP; with ``tangent`` (M, in, k) also returns d out / d (whatever x depends on)."""
    # Tangents are carried as (M, k, n) so each layer is one matrix product on the last axis.
    h, T = x, None if tangent is None else tangent.swapaxes(1, 2)
    last = len(layers) - 1
    for i, (W, b) in enumerate(layers):
        z = h @ W.T + b
        if T is not None:
            T = T @ W.T
        if i < last:
            h = xp.tanh(z)
            if T is not None:
                T = (1.0 - h * h)[:, None, :] * T
        else:
            h = z
    return h, None if T is None else T.swapaxes(1, 2)


def _coupling(xp, layers, cols, b, S, jac_rows=None, inverse=False):
    """One coupling layer on coordinate columns ``cols`` (list of (M,)); returns new cols
    (and new Jacobian rows if ``jac_rows`` is given: list of (M, D) rows of d x / d x0)."""
    D = len(cols)
    a_idx = [i for i in range(D) if i != b]
    a = xp.stack([cols[i] for i in a_idx], 1) if D > 2 else cols[a_idx[0]][:, None]
    if jac_rows is not None:
        W1 = layers[0][0]
        # d (W1 a) / d a is W1 for every point: start the tangent after the first layer.
        h1 = xp.tanh(a @ W1.T + layers[0][1])
        T1 = (1.0 - h1 * h1)[:, :, None] * W1[None]
        o, T = _mlp(xp, layers[1:], h1, T1)
    else:
        o, _ = _mlp(xp, layers, a)
    u = o[:, 0] / S
    s = S * xp.tanh(u)
    t = o[:, 1]
    es = xp.exp(s)
    new = list(cols)
    if inverse:
        new[b] = (cols[b] - t) / es
        return new
    new[b] = cols[b] * es + t
    if jac_rows is None:
        return new
    th = xp.tanh(u)
    ds = (1.0 - th * th)[:, None] * T[:, 0, :]  # (M, D-1)
    dt = T[:, 1, :]
    coef = cols[b][:, None] * es[:, None] * ds + dt  # d x'_b / d x_a
    row = es[:, None] * jac_rows[b]
    for j, i in enumerate(a_idx):
        row = row + coef[:, j : j + 1] * jac_rows[i]
    rows = list(jac_rows)
    rows[b] = row
    return new, rows


def _flow(xp, couplings, S, x, with_jac=False, tangent=None):
    """Normalised flow ``f``: (M, D) -> (M, D) [, (M, D, D)].

    With ``tangent`` (M, D, k) the second output is ``J @ tangent`` instead of ``J``
    (forward mode: one velocity costs one column, not D)."""
    D = x.shape[1]
    cols = [x[:, i] for i in range(D)]
    rows = None
    if tangent is not None:
        with_jac = True
        rows = [tangent[:, i, :] for i in range(D)]
    elif with_jac:
        eye = xp.eye(D, dtype=x.dtype)
        rows = [xp.ones_like(x[:, :1]) * eye[i][None, :] for i in range(D)]
    for k, layers in enumerate(couplings):
        if with_jac:
            cols, rows = _coupling(xp, layers, cols, k % D, S, rows)
        else:
            cols = _coupling(xp, layers, cols, k % D, S)
    y = xp.stack(cols, 1)
    return (y, xp.stack(rows, 1)) if with_jac else y


def _flow_inverse(xp, couplings, S, y):
    D = y.shape[1]
    cols = [y[:, i] for i in range(D)]
    for k in range(len(couplings) - 1, -1, -1):
        cols = _coupling(xp, couplings[k], cols, k % D, S, inverse=True)
    return xp.stack(cols, 1)


def _left_jacobian_coeffs(theta):
    """``(1 - cos t) / t^2`` and ``(t - sin t) / t^3`` with their series near 0."""
    small = theta < 1e-4
    if not small.any():  # the usual case: the series are not computed
        return (1.0 - np.cos(theta)) / theta**2, (theta - np.sin(theta)) / theta**3
    ts = np.where(small, 1.0, theta)
    a = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(ts)) / ts**2)
    b = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (ts - np.sin(ts)) / ts**3)
    return a, b


def _skew(v):
    """``[v]x`` as (..., 3, 3), filled in place (this runs at every evaluation)."""
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -w, y
    K[..., 1, 0], K[..., 1, 2] = w, -x
    K[..., 2, 0], K[..., 2, 1] = -y, x
    return K


def _report(mapping, local, remote, t0, converged, steps, extra) -> FitReport:
    ep, eq = mapping_errors(mapping, local, remote)
    eq_mean, eq_max = weighted_orientation_error(eq, local.orientation_weights)
    return FitReport(
        float(ep.mean()),
        eq_mean,
        time.perf_counter() - t0,
        converged=converged,
        kernels=len(mapping._couplings),
        iterations=steps,
        max_position_error_m=float(ep.max()),
        max_orientation_error_rad=eq_max,
        extra=extra,
    )


def _warn_not_converged(report: FitReport, why: str, pos_tol, ori_tol) -> None:
    warnings.warn(
        f"FlowMapping.fit {why}: position error {report.position_error_m:.3g} m "
        f"(tolerance {pos_tol:g}), orientation error "
        f"{report.orientation_error_rad:.3g} rad (tolerance {ori_tol:g}); returning "
        "the best mapping found (converged=False)",
        RuntimeWarning,
        stacklevel=3,
    )
