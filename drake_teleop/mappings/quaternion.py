"""Unit quaternions as ``[w, x, y, z]`` NumPy arrays, batched over leading axes.

The logarithm and exponential follow the paper (eqs. 5-6, after Zeestraten 2017):
``log(q) = arccos*(w) u / ||u||`` returns *half* the rotation angle times the axis,
and ``arccos*`` picks the representative with ``w >= 0`` so that ``q`` and ``-q`` (the
same rotation) have the same logarithm. Hence ``distance(qa, qb)`` lies in
``[0, pi/2]`` and the full rotation angle between the two is ``2 * distance``.

No Drake import here: this module is shared by the Drake-free mapping code.
"""

from __future__ import annotations

import numpy as np

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])

# Below this vector-part norm, log/exp switch to their series expansions.
_SMALL = 1e-12


def _empty_for(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """An uninitialised result of ``a``'s and ``b``'s broadcast shape (the usual case, equal
    shapes, without ``np.broadcast_shapes``' cost)."""
    return np.empty(a.shape if a.shape == b.shape else np.broadcast_shapes(a.shape, b.shape))


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (broadcast over leading axes)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    # Filled in place rather than stacked: this runs at every mapping evaluation, where
    # NumPy's per-call overhead outweighs the arithmetic on one quaternion.
    out = _empty_for(a, b)
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse, for unit quaternions)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def normalize(q: np.ndarray) -> np.ndarray:
    """Scale to unit norm."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def canonical(q: np.ndarray) -> np.ndarray:
    """The representative of ``{q, -q}`` with ``w >= 0``."""
    q = np.asarray(q, dtype=float)
    return np.where(q[..., :1] < 0.0, -q, q)


def log(q: np.ndarray) -> np.ndarray:
    """Paper's quaternion logarithm, ``(..., 4) -> (..., 3)``; ``||log q|| <= pi/2``."""
    q = canonical(q)
    w = np.clip(q[..., 0], -1.0, 1.0)
    u = q[..., 1:]
    nu = np.linalg.norm(u, axis=-1)
    # atan2 is accurate near both w = 1 and w = 0, unlike arccos(w).
    half = np.arctan2(nu, w)
    scale = np.where(nu > _SMALL, half / np.where(nu > _SMALL, nu, 1.0), 1.0)
    return u * scale[..., None]


def exp(r: np.ndarray) -> np.ndarray:
    """Paper's quaternion exponential, ``(..., 3) -> (..., 4)``: ``[cos|r|, sin|r| r/|r|]``."""
    r = np.asarray(r, dtype=float)
    n = np.linalg.norm(r, axis=-1)
    big = n > _SMALL
    # Away from 0 (every sample of a mapping in use) the series branch is not computed.
    sinc = np.sin(n) / n if big.all() else np.where(big, np.sin(n) / np.where(big, n, 1.0), 1.0)
    out = np.empty(r.shape[:-1] + (4,))
    out[..., 0] = np.cos(n)
    out[..., 1:] = r * sinc[..., None]
    return out


def power(q: np.ndarray, t) -> np.ndarray:
    """``q ** t``: slerp from the identity along the shortest path (``exp(t log q)``)."""
    t = np.asarray(t, dtype=float)
    return exp(log(q) * t[..., None])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of 3-vectors (broadcast over leading axes), in the same floats: each
    entry is the same two products and difference, without ``np.cross``'s axis moves."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = _empty_for(a, b)
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate 3-vectors ``v`` by unit quaternions ``q``."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * cross(u, v)
    return v + w * t + cross(u, t)


def distance(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Paper's eq. 9, ``||log(qa * conj(qb))||`` in ``[0, pi/2]`` (half the rotation angle)."""
    return np.linalg.norm(log(multiply(qa, conjugate(qb))), axis=-1)


def angle(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Full rotation angle in radians between ``qa`` and ``qb``, ``2 * distance``."""
    return 2.0 * distance(qa, qb)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (``w >= 0``) of rotation matrices ``(..., 3, 3)``."""
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    # Shepperd's method: pick the largest of the four candidates for stability.
    cand = np.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22],
        axis=-1,
    )
    k = np.argmax(cand, axis=-1)
    s = 2.0 * np.sqrt(np.maximum(np.take_along_axis(cand, k[..., None], -1)[..., 0], 1e-300))
    r21, r12 = R[..., 2, 1], R[..., 1, 2]
    r02, r20 = R[..., 0, 2], R[..., 2, 0]
    r10, r01 = R[..., 1, 0], R[..., 0, 1]
    q = np.stack(
        [
            np.select(
                [k == 0, k == 1, k == 2], [s / 4, (r21 - r12) / s, (r02 - r20) / s], (r10 - r01) / s
            ),
            np.select(
                [k == 0, k == 1, k == 2], [(r21 - r12) / s, s / 4, (r01 + r10) / s], (r02 + r20) / s
            ),
            np.select(
                [k == 0, k == 1, k == 2], [(r02 - r20) / s, (r01 + r10) / s, s / 4], (r12 + r21) / s
            ),
            np.select(
                [k == 0, k == 1, k == 2], [(r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s], s / 4
            ),
        ],
        axis=-1,
    )
    return canonical(normalize(q))


def from_axis_angle(axis: np.ndarray, theta) -> np.ndarray:
    """Quaternions rotating by ``theta`` radians about unit ``axis``."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(theta, dtype=float)
    return np.concatenate([np.cos(half)[..., None], axis * np.sin(half)[..., None]], axis=-1)


def from_yaw(yaw) -> np.ndarray:
    """Quaternions of rotations by ``yaw`` radians about z (the 2D case)."""
    half = 0.5 * np.asarray(yaw, dtype=float)
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, zero, np.sin(half)], axis=-1)


def to_yaw(q: np.ndarray) -> np.ndarray:
    """Yaw angle in ``[-pi, pi)`` of rotations about z."""
    q = np.asarray(q, dtype=float)
    return (2.0 * np.arctan2(q[..., 3], q[..., 0]) + np.pi) % (2 * np.pi) - np.pi
