"""The scripted operator's numeric kernels (compiled: they run at 1 kHz)."""

import numba
import numpy as np


@numba.njit(cache=True)
def min_jerk_target(start, start_width, t_segment, done, goal, duration, width, t, out):
    """Hand target ``[p (3), q (4), w (3), v (3), width]`` of the current segment at ``t``.

    ``start`` is the segment's start pose ``[p, q_wxyz]``.
    """
    if done != 0.0:
        out[:7] = start
        out[7:13] = 0.0
        out[13] = start_width
        return
    if duration <= 0.0:
        s, ds = 1.0, 0.0
    else:
        tau = min(max((t - t_segment) / duration, 0.0), 1.0)
        t2 = tau * tau
        s = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2)
        ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2) / duration
    for k in range(3):
        dp = goal[k] - start[k]
        out[k] = start[k] + s * dp
        out[10 + k] = ds * dp
    # Slerp from q0 to the goal: q = exp(s r) q0 with r = log(goal * conj(q0)) (half angle).
    r = _log_err(goal[3:7], start[3:7])
    n = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    c = np.cos(s * n)
    sn = np.sin(s * n) / n if n > 1e-12 else s
    e = np.array([c, sn * r[0], sn * r[1], sn * r[2]])
    out[3:7] = _qmul(e, start[3:7])
    for k in range(3):
        out[7 + k] = 2.0 * ds * r[k]
    out[13] = start_width + s * (width - start_width)


@numba.njit(cache=True)
def hand_wrench(tgt, pose, V, gains, out):
    """Saturated spring-damper ``[torque, force]`` pulling the end effector to the target."""
    k, d, kr, dr, fmax, mmax = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5]
    r = _log_err(tgt[3:7], pose[3:7])
    f = np.empty(3)
    m = np.empty(3)
    for i in range(3):
        f[i] = k * (tgt[i] - pose[i]) + d * (tgt[10 + i] - V[3 + i])
        m[i] = kr * 2.0 * r[i] + dr * (tgt[7 + i] - V[i])
    nf = np.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
    if nf > fmax:
        f *= fmax / nf
    nm = np.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    if nm > mmax:
        m *= mmax / nm
    out[:3] = m
    out[3:] = f


@numba.njit(cache=True)
def _qmul(a, b):
    return np.array(
        [
            a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
        ]
    )


@numba.njit(cache=True)
def _log_err(qa, qb):
    """The paper's ``log(qa * conj(qb))`` (half the rotation angle times the axis)."""
    e = _qmul(qa, np.array([qb[0], -qb[1], -qb[2], -qb[3]]))
    if e[0] < 0.0:
        e = -e
    n = np.sqrt(e[1] * e[1] + e[2] * e[2] + e[3] * e[3])
    sc = np.arctan2(n, e[0]) / n if n > 1e-12 else 1.0
    return e[1:] * sc
