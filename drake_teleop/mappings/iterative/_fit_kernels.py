"""Compiled (numba) loops of the iterative mapping's fit: Algorithm 1 of the paper, one
layer per iteration, each kernel's width found by a bounded scalar search.

The fit writes the packed layer table that
:mod:`drake_teleop.mappings.iterative._kernels` describes and evaluates, with that
module's quaternion helpers. Numba compiles those helpers into this module's cached
functions but checks the cache against this file only, so an edit of the helpers would
leave a stale cache here: :func:`drop_stale_cache` removes this module's cache files that
are older than the helpers' file before numba loads them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit

from drake_teleop.mappings.iterative._kernels import (
    _half_angle,
    _power,
    _qmul,
)


def drop_stale_cache(module: Path, helpers: Path, cache_dir: Path) -> list[Path]:
    """Deletes ``module``'s numba cache files in ``cache_dir`` older than ``helpers``.

    Returns:
        The files deleted (none when the cache is current or absent).
    """
    try:
        t_helpers = helpers.stat().st_mtime
    except OSError:
        return []
    stale = []
    for f in cache_dir.glob(f"{module.stem}.*.nb[ic]"):
        try:
            if f.stat().st_mtime < t_helpers:
                f.unlink()
                stale.append(f)
        except OSError:  # another process got there first
            pass
    return stale


# Before any kernel below is first called (numba loads a cache then, not at decoration).
_HERE = Path(__file__)
drop_stale_cache(_HERE, _HERE.with_name("_kernels.py"), _HERE.parent / "__pycache__")


@njit(cache=True)
def _objective(rotation, x, X, d2, dirv, wq):
    """Mean position error (``rotation`` False, ``x = rho1``) or mean orientation distance
    (``x = log rho2``, weighted by ``wq``) after adding one layer with direction ``dirv`` to
    the current state.

    ``X`` is ``Z_x - B_x`` (N, D) or ``Z_q * conj(B_q)`` (N, 4); ``d2`` the squared distances
    of ``Z_x`` to the kernel centre; ``wq`` (N,) the orientation weights (sum > 0).
    """
    N = X.shape[0]
    total = 0.0
    if rotation:
        rho2sq = math.exp(2.0 * x)
        rn = math.sqrt(dirv[0] * dirv[0] + dirv[1] * dirv[1] + dirv[2] * dirv[2])
        wsum = 0.0
        for i in range(N):
            if wq[i] == 0.0:
                continue
            fw, fx, fy, fz = _power(dirv[0], dirv[1], dirv[2], rn, math.exp(-rho2sq * d2[i]))
            qw, qx, qy, qz = _qmul(fw, fx, fy, fz, X[i, 0], X[i, 1], X[i, 2], X[i, 3])
            total += wq[i] * _half_angle(qw, qx, qy, qz)
            wsum += wq[i]
        return total / wsum
    else:
        D = X.shape[1]
        rho1sq = x * x
        for i in range(N):
            k = math.exp(-rho1sq * d2[i])
            s = 0.0
            for a in range(D):
                t = X[i, a] + k * dirv[a]
                s += t * t
            total += math.sqrt(s)
    return total / N


@njit(cache=True)
def _fminbound(rotation, lo, hi, xatol, X, d2, dirv, wq):
    """Brent's bounded scalar minimiser (golden section + parabolic steps), a transcription
    of scipy.optimize.fminbound; it never evaluates the (open) interval's end points."""
    maxfun = 500
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = lo, hi
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = 0.0
    e = 0.0
    x = xf
    fx = _objective(rotation, x, X, d2, dirv, wq)
    num = 1
    ffulc = fx
    fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if abs(p) < abs(0.5 * q * r) and p > q * (a - xf) and p < q * (b - xf):
                rat = p / q
                x = xf + rat
                if (x - a) < tol2 or (b - x) < tol2:
                    rat = tol1 if xm >= xf else -tol1
            else:
                golden = True
        if golden:
            e = (a - xf) if xf >= xm else (b - xf)
            rat = golden_mean * e
        step = max(abs(rat), tol1)
        x = xf + step if rat >= 0.0 else xf - step
        fu = _objective(rotation, x, X, d2, dirv, wq)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxfun:
            break
    return xf, num


@njit(cache=True)
def errors(Zx, Zq, Bx, Bq):
    """Per-point position error and full rotation angle between the state and the targets."""
    N, D = Zx.shape
    ep = np.empty(N)
    eq = np.empty(N)
    for i in range(N):
        s = 0.0
        for a in range(D):
            t = Zx[i, a] - Bx[i, a]
            s += t * t
        ep[i] = math.sqrt(s)
        qw, qx, qy, qz = _qmul(
            Zq[i, 0], Zq[i, 1], Zq[i, 2], Zq[i, 3], Bq[i, 0], -Bq[i, 1], -Bq[i, 2], -Bq[i, 3]
        )
        eq[i] = 2.0 * _half_angle(qw, qx, qy, qz)
    return ep, eq


@njit(cache=True)
def _weighted_mean(e, w, wsum):
    """``sum w e / wsum``, 0 when no point is weighted."""
    if wsum <= 0.0:
        return 0.0
    total = 0.0
    for i in range(e.shape[0]):
        total += w[i] * e[i]
    return total / wsum


@njit(cache=True)
def fit_layers(
    Zx,
    Zq,
    Bx,
    Bq,
    wq,
    L,
    start,
    stop,
    mu,
    beta1,
    beta2,
    tol_p,
    tol_q,
    log_rho2_lo,
    log_rho2_hi,
    patience,
    stats,
):
    """Algorithm 1 of the paper, iterations ``start .. stop - 1``, updating ``Z`` in place.

    Writes layer ``j`` into row ``j`` of ``L`` and returns the number of layers made. Stops
    early when both mean errors are within tolerance. A kind of kernel whose error already
    meets its tolerance is not added (its layer part stays zero), which cannot undo the
    other kind: rotations do not move positions and translations after the last rotation
    do not change ``g`` at the fitted points.

    Greedy steps can make the errors grow where the data defeat the method (points closer
    than the kernel width that the bound on rho1 allows, with unrelated targets). The
    state's score ``max(mean_p / tol_p, mean_q / tol_q)`` is tracked: ``stats[3]`` holds the
    best score so far and ``stats[4]`` its layer count (carried across calls; start with
    ``inf, -1``). With ``patience > 0`` the loop stops once ``patience`` layers passed
    without a better score, setting ``stats[5] = 1``.

    ``wq`` (N,) weighs each point's rotation angle in the orientation mean (0: the point's
    orientation is free: it is never picked as a rotation centre and costs nothing).

    ``stats`` (6,) also receives the mean position error, mean rotation angle (``[0]``,
    ``[1]``) and the number of objective evaluations (``[2]``).
    """
    N, D = Zx.shape
    cv, cr1, cc2, cr, crn, cr2 = D, 2 * D, 2 * D + 1, 3 * D + 1, 3 * D + 4, 3 * D + 5
    X = np.empty((N, D))
    E = np.empty((N, 4))
    d2 = np.empty(N)
    dirv = np.empty(D)
    r = np.empty(3)
    wsum = wq.sum()
    evals = 0
    j = start
    while j < stop:
        ep, eq = errors(Zx, Zq, Bx, Bq)
        mean_p = ep.mean()
        mean_q = _weighted_mean(eq, wq, wsum)
        if mean_p <= tol_p and mean_q <= tol_q:
            break
        score = max(mean_p / tol_p, mean_q / tol_q)
        if score < stats[3]:
            stats[3] = score
            stats[4] = j
        elif patience > 0 and j - stats[4] >= patience:
            stats[5] = 1.0
            break
        for col in range(L.shape[1]):
            L[j, col] = 0.0
        if mean_q > tol_q:
            n = np.argmax(wq * eq)
            for i in range(N):
                E[i, 0], E[i, 1], E[i, 2], E[i, 3] = _qmul(
                    Zq[i, 0],
                    Zq[i, 1],
                    Zq[i, 2],
                    Zq[i, 3],
                    Bq[i, 0],
                    -Bq[i, 1],
                    -Bq[i, 2],
                    -Bq[i, 3],
                )
                s = 0.0
                for a in range(D):
                    t = Zx[i, a] - Zx[n, a]
                    s += t * t
                d2[i] = s
            # The paper prints v2 = (qhat_n * conj(q'_n))^beta2, which turns qhat_n away
            # from q'_n; the rotation toward the target is (q'_n * conj(qhat_n))^beta2, whose
            # log is -beta2 log(E_n) with E_n = qhat_n * conj(q'_n).
            ew, ex, ey, ez = E[n, 0], E[n, 1], E[n, 2], E[n, 3]
            if ew < 0.0:
                ew, ex, ey, ez = -ew, -ex, -ey, -ez
            un = math.sqrt(ex * ex + ey * ey + ez * ez)
            scale = -beta2 * math.atan2(un, ew) / un
            r[0] = scale * ex
            r[1] = scale * ey
            r[2] = scale * ez
            xatol = 1e-5 * (log_rho2_hi - log_rho2_lo)
            s_opt, nev = _fminbound(True, log_rho2_lo, log_rho2_hi, xatol, E, d2, r, wq)
            evals += nev
            # Brent finds a local minimum and never evaluates the interval's ends. Where it
            # settled away from the narrow end, the narrowest kernel (turning the worst point
            # nearly alone) may be clearly better: with neighbours turned opposite ways a
            # wide kernel that turns them all is a local minimum that makes the error grow,
            # and the greedy loop then stalls (found by tests/test_properties.py). "Clearly"
            # (1e-6) leaves every fit of the shipped scenes as it was, bit for bit.
            if s_opt < log_rho2_hi - 10.0 * xatol:
                evals += 2
                f_opt = _objective(True, s_opt, E, d2, r, wq)
                if _objective(True, log_rho2_hi, E, d2, r, wq) < f_opt - 1e-6 * (1.0 + f_opt):
                    s_opt = log_rho2_hi
            rho2sq = math.exp(2.0 * s_opt)
            rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
            for a in range(D):
                L[j, cc2 + a] = Zx[n, a]
            L[j, cr] = r[0]
            L[j, cr + 1] = r[1]
            L[j, cr + 2] = r[2]
            L[j, crn] = rn
            L[j, cr2] = rho2sq
            for i in range(N):
                fw, fx, fy, fz = _power(r[0], r[1], r[2], rn, math.exp(-rho2sq * d2[i]))
                Zq[i, 0], Zq[i, 1], Zq[i, 2], Zq[i, 3] = _qmul(
                    fw, fx, fy, fz, Zq[i, 0], Zq[i, 1], Zq[i, 2], Zq[i, 3]
                )
        if mean_p > tol_p:
            m = np.argmax(ep)
            vn = 0.0
            for a in range(D):
                dirv[a] = beta1 * (Bx[m, a] - Zx[m, a])
                vn += dirv[a] * dirv[a]
            vn = math.sqrt(vn)
            for i in range(N):
                s = 0.0
                for a in range(D):
                    X[i, a] = Zx[i, a] - Bx[i, a]
                    t = Zx[i, a] - Zx[m, a]
                    s += t * t
                d2[i] = s
            rho_hi = mu * math.exp(0.5) / (math.sqrt(2.0) * vn)
            rho1, nev = _fminbound(False, 0.0, rho_hi, 1e-5 * rho_hi, X, d2, dirv, wq)
            evals += nev
            rho1sq = rho1 * rho1
            for a in range(D):
                L[j, a] = Zx[m, a]
                L[j, cv + a] = dirv[a]
            L[j, cr1] = rho1sq
            for i in range(N):
                k = math.exp(-rho1sq * d2[i])
                for a in range(D):
                    Zx[i, a] += k * dirv[a]
        j += 1
    ep, eq = errors(Zx, Zq, Bx, Bq)
    stats[0] = ep.mean()
    stats[1] = _weighted_mean(eq, wq, wsum)
    stats[2] = evals
    score = max(stats[0] / tol_p, stats[1] / tol_q)
    if score < stats[3]:
        stats[3] = score
        stats[4] = j
    return j
