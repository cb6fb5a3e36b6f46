"""Compiled (numba) loops of the iterative mapping's evaluation over all layers: poses,
inverse poses, derivatives and velocities.

Layer ``j`` (``j = 1..K``) is a locally weighted rotation followed by a locally weighted
translation (the paper's Section IV-A). With ``z_0 = x``:

    k2_j = exp(-rho2_j^2 ||z_{j-1} - c2_j||^2),   f_j = v2_j ** k2_j = exp(k2_j r_j),
    k1_j = exp(-rho1_j^2 ||z_{j-1} - c1_j||^2),   z_j = z_{j-1} + k1_j v1_j,

so ``phi_x(x) = z_K`` and ``g(x) = f_K * ... * f_1`` (latest on the left). ``r_j = log v2_j``
(half the rotation angle times the axis). A layer with ``v1_j = 0`` has no translation and
one with ``r_j = 0`` no rotation.

All layers are packed into one ``(K, 3 D + 6)`` float64 table so that a single-pose call
unboxes one array instead of eight: columns ``[c1 (D), v1 (D), rho1^2, c2 (D), r (3), |r|,
rho2^2]``. Every function takes writable C-contiguous float64 arrays only, so each
compiles once.

The fit that writes the table (Algorithm 1) is in
:mod:`drake_teleop.mappings.iterative._fit_kernels`; it compiles this module's quaternion
helpers (``_qmul``, ``_power``, ``_half_angle``) into its own cached code. Numba checks a
cached function against its own file only (numba's "cache invalidation fails to
recognize changes in functions defined in a different file"), so that module deletes its
cache files older than this file when it is imported.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# A kernel whose exponent rho^2 d^2 exceeds this is below 2e-22: adding it changes no
# position or quaternion entry of magnitude > 1e-6 in double precision, and its derivative
# (2 rho^2 d k <= 2 sqrt(50) rho e^-50) is as negligible. Skipping it is exact to rounding.
_SKIP = 50.0
# Backward: rho |z_j - c| <= rho |z_{j-1} - c| + rho |v| with rho |v| < sqrt(e/2) < 1.2, so
# (sqrt(50) + 1.2)^2 < 70 guarantees the forward pass skipped that layer too.
_SKIP_BACKWARD = 70.0


def layer_columns(dim: int) -> int:
    """Width of the packed layer table for dimension ``dim``."""
    return 3 * dim + 6


@njit(cache=True)
def _qmul(aw, ax, ay, az, bw, bx, by, bz):
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@njit(cache=True)
def _power(rx, ry, rz, rn, k):
    """``v ** k = exp(k log v)`` for ``log v = (rx, ry, rz)`` of norm ``rn > 0``."""
    ang = k * rn
    s = math.sin(ang) / rn
    return math.cos(ang), s * rx, s * ry, s * rz


@njit(cache=True)
def _rotate(qw, qx, qy, qz, vx, vy, vz):
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    return (
        vx + qw * tx + qy * tz - qz * ty,
        vy + qw * ty + qz * tx - qx * tz,
        vz + qw * tz + qx * ty - qy * tx,
    )


@njit(cache=True)
def _half_angle(qw, qx, qy, qz):
    # ||log q|| of the paper (arccos* picks w >= 0); atan2 stays accurate near 0 and pi/2.
    return math.atan2(math.sqrt(qx * qx + qy * qy + qz * qz), abs(qw))


@njit(cache=True)
def _dist2(L, j, col, z, D):
    s = 0.0
    for a in range(D):
        t = z[a] - L[j, col + a]
        s += t * t
    return s


@njit(cache=True)
def pose(L, P, Q, apply):
    """``(phi_x(P), g(P))`` for ``P`` (M, D), or ``(phi_x(P), g(P) * Q)`` if ``apply``.

    ``Q`` is (M, 4) when ``apply`` and unused (any (., 4) array) otherwise.
    """
    M, D = P.shape
    K = L.shape[0]
    cv, cr1, cc2, cr, crn, cr2 = D, 2 * D, 2 * D + 1, 3 * D + 1, 3 * D + 4, 3 * D + 5
    Z = P.copy()
    G = np.empty((M, 4))
    for i in range(M):
        z = Z[i]
        gw, gx, gy, gz = 1.0, 0.0, 0.0, 0.0
        for j in range(K):
            rn = L[j, crn]
            if rn > 0.0:
                e = L[j, cr2] * _dist2(L, j, cc2, z, D)
                if e < _SKIP:
                    fw, fx, fy, fz = _power(L[j, cr], L[j, cr + 1], L[j, cr + 2], rn, math.exp(-e))
                    gw, gx, gy, gz = _qmul(fw, fx, fy, fz, gw, gx, gy, gz)
            rho1sq = L[j, cr1]
            if rho1sq > 0.0:
                e = rho1sq * _dist2(L, j, 0, z, D)
                if e < _SKIP:
                    k = math.exp(-e)
                    for a in range(D):
                        z[a] += k * L[j, cv + a]
        if apply:
            gw, gx, gy, gz = _qmul(gw, gx, gy, gz, Q[i, 0], Q[i, 1], Q[i, 2], Q[i, 3])
        G[i, 0] = gw
        G[i, 1] = gx
        G[i, 2] = gy
        G[i, 3] = gz
    return Z, G


@njit(cache=True)
def _solve_t(a, v, rho1sq, D):
    """Root on (0, 1] of ``t = exp(-rho^2 ||a - t v||^2)``: safeguarded Newton.

    ``f(t) = t - k(t)`` is increasing with ``f' >= 1 - rho |v| sqrt(2/e) > 0`` under the
    paper's bound on rho, ``f(0) < 0 <= f(1)``, hence exactly one root in the bracket.
    """
    aa = 0.0
    va = 0.0
    vv = 0.0
    for b in range(D):
        aa += a[b] * a[b]
        va += v[b] * a[b]
        vv += v[b] * v[b]
    lo = 0.0
    hi = 1.0
    t = math.exp(-rho1sq * aa)
    for _ in range(60):
        k = math.exp(-rho1sq * (aa - 2.0 * t * va + t * t * vv))
        f = t - k
        if f == 0.0:
            break
        if f < 0.0:
            lo = t
        else:
            hi = t
        df = 1.0 - 2.0 * rho1sq * k * (va - t * vv)
        tn = t - f / df
        if not (lo < tn < hi):
            tn = 0.5 * (lo + hi)
        if abs(tn - t) <= 4e-16:
            t = tn
            break
        t = tn
    return t


@njit(cache=True)
def inverse_pose(L, P2, Q2, apply):
    """``(p, g(p))`` with ``p = phi_x^-1(P2)``, or ``(p, conj(g(p)) * Q2)`` if ``apply``;
    the translations are undone in reverse order."""
    M, D = P2.shape
    K = L.shape[0]
    cv, cr1, cc2, cr, crn, cr2 = D, 2 * D, 2 * D + 1, 3 * D + 1, 3 * D + 4, 3 * D + 5
    Z = P2.copy()
    G = np.empty((M, 4))
    a = np.empty(D)
    v = np.empty(D)
    for i in range(M):
        z = Z[i]
        gw, gx, gy, gz = 1.0, 0.0, 0.0, 0.0
        for j in range(K - 1, -1, -1):
            rho1sq = L[j, cr1]
            if rho1sq > 0.0:
                for b in range(D):
                    a[b] = z[b] - L[j, b]
                    v[b] = L[j, cv + b]
                if rho1sq * _dist2(L, j, 0, z, D) < _SKIP_BACKWARD:
                    t = _solve_t(a, v, rho1sq, D)
                    for b in range(D):
                        z[b] -= t * v[b]
            # z is now z_{j-1}; g = f_K ... f_1 builds by multiplying on the right.
            rn = L[j, crn]
            if rn > 0.0:
                e = L[j, cr2] * _dist2(L, j, cc2, z, D)
                if e < _SKIP:
                    fw, fx, fy, fz = _power(L[j, cr], L[j, cr + 1], L[j, cr + 2], rn, math.exp(-e))
                    gw, gx, gy, gz = _qmul(gw, gx, gy, gz, fw, fx, fy, fz)
        if apply:
            gw, gx, gy, gz = _qmul(gw, -gx, -gy, -gz, Q2[i, 0], Q2[i, 1], Q2[i, 2], Q2[i, 3])
        G[i, 0] = gw
        G[i, 1] = gx
        G[i, 2] = gy
        G[i, 3] = gz
    return Z, G


@njit(cache=True)
def derivatives(L, P):
    """``(phi_x, g, J (M, D, D), W (M, 3, D))`` by forward accumulation through the layers.

    Per layer, with ``z = z_{j-1}`` and ``J = dz/dx``:
    ``dk/dx = -2 rho^2 k (z - c)^T J``; the rotation adds ``W <- R(f_j) W + 2 r_j dk2/dx``
    (``d/dk exp(k r) = r * exp(k r)``, world angular velocity ``2 r dk/dt``), and the
    translation ``J <- J + v1 dk1/dx``.
    """
    M, D = P.shape
    K = L.shape[0]
    cv, cr1, cc2, cr, crn, cr2 = D, 2 * D, 2 * D + 1, 3 * D + 1, 3 * D + 4, 3 * D + 5
    Z = P.copy()
    G = np.empty((M, 4))
    J = np.zeros((M, D, D))
    W = np.zeros((M, 3, D))
    grad = np.empty(D)
    for i in range(M):
        z = Z[i]
        Ji = J[i]
        Wi = W[i]
        for a in range(D):
            Ji[a, a] = 1.0
        gw, gx, gy, gz = 1.0, 0.0, 0.0, 0.0
        for j in range(K):
            rn = L[j, crn]
            if rn > 0.0:
                e = L[j, cr2] * _dist2(L, j, cc2, z, D)
                if e < _SKIP:
                    k = math.exp(-e)
                    fw, fx, fy, fz = _power(L[j, cr], L[j, cr + 1], L[j, cr + 2], rn, k)
                    gw, gx, gy, gz = _qmul(fw, fx, fy, fz, gw, gx, gy, gz)
                    c = -2.0 * L[j, cr2] * k
                    for b in range(D):
                        acc = 0.0
                        for a in range(D):
                            acc += (z[a] - L[j, cc2 + a]) * Ji[a, b]
                        wx, wy, wz = _rotate(fw, fx, fy, fz, Wi[0, b], Wi[1, b], Wi[2, b])
                        dk = 2.0 * c * acc
                        Wi[0, b] = wx + dk * L[j, cr]
                        Wi[1, b] = wy + dk * L[j, cr + 1]
                        Wi[2, b] = wz + dk * L[j, cr + 2]
            rho1sq = L[j, cr1]
            if rho1sq > 0.0:
                e = rho1sq * _dist2(L, j, 0, z, D)
                if e < _SKIP:
                    k = math.exp(-e)
                    c = -2.0 * rho1sq * k
                    for b in range(D):
                        acc = 0.0
                        for a in range(D):
                            acc += (z[a] - L[j, a]) * Ji[a, b]
                        grad[b] = c * acc
                    for a in range(D):
                        va = L[j, cv + a]
                        for b in range(D):
                            Ji[a, b] += va * grad[b]
                    for a in range(D):
                        z[a] += k * L[j, cv + a]
        G[i, 0] = gw
        G[i, 1] = gx
        G[i, 2] = gy
        G[i, 3] = gz
    return Z, G, J, W


@njit(cache=True)
def forward_velocity(L, P, V, Wang):
    """``(J v, R(g) w + W v)`` by propagating the tangent ``dz/dt`` through the layers."""
    M, D = P.shape
    K = L.shape[0]
    cv, cr1, cc2, cr, crn, cr2 = D, 2 * D, 2 * D + 1, 3 * D + 1, 3 * D + 4, 3 * D + 5
    z = np.empty(D)
    V2 = V.copy()
    W2 = np.empty((M, 3))
    for i in range(M):
        dz = V2[i]
        for a in range(D):
            z[a] = P[i, a]
        gw, gx, gy, gz = 1.0, 0.0, 0.0, 0.0
        ox, oy, oz = 0.0, 0.0, 0.0  # angular velocity of g(x(t)), world frame
        for j in range(K):
            rn = L[j, crn]
            if rn > 0.0:
                e = L[j, cr2] * _dist2(L, j, cc2, z, D)
                if e < _SKIP:
                    k = math.exp(-e)
                    fw, fx, fy, fz = _power(L[j, cr], L[j, cr + 1], L[j, cr + 2], rn, k)
                    gw, gx, gy, gz = _qmul(fw, fx, fy, fz, gw, gx, gy, gz)
                    acc = 0.0
                    for a in range(D):
                        acc += (z[a] - L[j, cc2 + a]) * dz[a]
                    dk = -4.0 * L[j, cr2] * k * acc
                    ox, oy, oz = _rotate(fw, fx, fy, fz, ox, oy, oz)
                    ox += dk * L[j, cr]
                    oy += dk * L[j, cr + 1]
                    oz += dk * L[j, cr + 2]
            rho1sq = L[j, cr1]
            if rho1sq > 0.0:
                e = rho1sq * _dist2(L, j, 0, z, D)
                if e < _SKIP:
                    k = math.exp(-e)
                    acc = 0.0
                    for a in range(D):
                        acc += (z[a] - L[j, a]) * dz[a]
                    dk = -2.0 * rho1sq * k * acc
                    for a in range(D):
                        va = L[j, cv + a]
                        z[a] += k * va
                        dz[a] += dk * va
        wx, wy, wz = _rotate(gw, gx, gy, gz, Wang[i, 0], Wang[i, 1], Wang[i, 2])
        W2[i, 0] = wx + ox
        W2[i, 1] = wy + oy
        W2[i, 2] = wz + oz
    return V2, W2


@njit(cache=True)
def backward_velocity(L, P2, V2, W2):
    """``v = J^-1 v2``, ``w = R(g)^T (w2 - W v)`` in one reverse sweep.

    Each translation layer's Jacobian ``I + v1 grad(k1)^T`` inverts by Sherman-Morrison;
    ``W v`` sums ``R(f_K ... f_{j+1}) 2 r_j dk2_j/dt``, and the prefix ``f_K ... f_{j+1}``
    is exactly the partial product the reverse sweep holds when it reaches layer ``j``.
    """
    M, D = P2.shape
    K = L.shape[0]
    cv, cr1, cc2, cr, crn, cr2 = D, 2 * D, 2 * D + 1, 3 * D + 1, 3 * D + 4, 3 * D + 5
    z = np.empty(D)
    a = np.empty(D)
    v = np.empty(D)
    Vout = V2.copy()
    Wout = np.empty((M, 3))
    for i in range(M):
        dz = Vout[i]
        for b in range(D):
            z[b] = P2[i, b]
        gw, gx, gy, gz = 1.0, 0.0, 0.0, 0.0
        ox, oy, oz = 0.0, 0.0, 0.0
        for j in range(K - 1, -1, -1):
            rho1sq = L[j, cr1]
            if rho1sq > 0.0 and rho1sq * _dist2(L, j, 0, z, D) < _SKIP_BACKWARD:
                for b in range(D):
                    a[b] = z[b] - L[j, b]
                    v[b] = L[j, cv + b]
                t = _solve_t(a, v, rho1sq, D)
                for b in range(D):
                    z[b] -= t * v[b]
                e = rho1sq * _dist2(L, j, 0, z, D)
                if e < _SKIP:
                    k = math.exp(-e)
                    c = -2.0 * rho1sq * k
                    gdz = 0.0
                    gv = 0.0
                    for b in range(D):
                        gb = c * (z[b] - L[j, b])
                        gdz += gb * dz[b]
                        gv += gb * v[b]
                    s = gdz / (1.0 + gv)
                    for b in range(D):
                        dz[b] -= s * v[b]
            rn = L[j, crn]
            if rn > 0.0:
                e = L[j, cr2] * _dist2(L, j, cc2, z, D)
                if e < _SKIP:
                    k = math.exp(-e)
                    acc = 0.0
                    for b in range(D):
                        acc += (z[b] - L[j, cc2 + b]) * dz[b]
                    dk = -4.0 * L[j, cr2] * k * acc
                    tx, ty, tz = _rotate(
                        gw, gx, gy, gz, dk * L[j, cr], dk * L[j, cr + 1], dk * L[j, cr + 2]
                    )
                    ox += tx
                    oy += ty
                    oz += tz
                    fw, fx, fy, fz = _power(L[j, cr], L[j, cr + 1], L[j, cr + 2], rn, k)
                    gw, gx, gy, gz = _qmul(gw, gx, gy, gz, fw, fx, fy, fz)
        # w = R(g)^T (w2 - W v).
        wx, wy, wz = _rotate(gw, -gx, -gy, -gz, W2[i, 0] - ox, W2[i, 1] - oy, W2[i, 2] - oz)
        Wout[i, 0] = wx
        Wout[i, 1] = wy
        Wout[i, 2] = wz
    return Vout, Wout
