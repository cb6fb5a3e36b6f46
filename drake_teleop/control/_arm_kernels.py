"""Compiled (numba) rigid-body kinematics and dynamics of one arm: forward kinematics, the
end effector's spatial velocity Jacobian, the bias (Coriolis, centrifugal, gyroscopic)
and gravity terms, and the mass matrix. Drake-free: :mod:`drake_teleop.control.arm_model`
reads the tables below from a ``MultibodyPlant`` once.

The arm is a tree of ``n`` links, one per one-degree-of-freedom joint, in an order where
each link's parent comes first (``parent[i] < i``; ``-1`` is the world). Joint ``i``
moves link ``i`` relative to its parent ``P``::

    X_PL(q_i) = X_PF[i] * X_FM(q_i) * X_ML[i]

with ``X_FM`` a rotation by ``q_i`` about ``axis[i]`` (``kind[i] == 0``, revolute) or a
translation by ``q_i axis[i]`` (``kind[i] == 1``, prismatic); ``axis[i]`` is a unit vector
in ``F`` (and ``M``). Everything welded to a link, or attached to it by a joint that stays
at one position (e.g. the fingers of a hand the controller does not move), is lumped into
the link's inertia: ``mass[i]``, the centre of mass ``com[i]`` (in the link frame) and the
rotational inertia ``I_cm[i]`` about the centre of mass, in the link frame.

Spatial vectors are Drake's order ``[angular; linear]``. The recursions work in world
coordinates about the world origin (Featherstone's spatial algebra): the motion axis of
joint ``i`` is ``S_i = [a; p x a]`` (revolute about the line through ``p`` along ``a``)
or ``[0; a]`` (prismatic). Every function takes C-contiguous float64 (and int64) arrays,
so each compiles once.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

REVOLUTE = 0
PRISMATIC = 1


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def link_poses(q, parent, kind, axis, R_PF, p_PF, R_ML, p_ML, R_WL, p_WL, S):
    """Each link's pose in the world (``R_WL[i]``, ``p_WL[i]``) and its joint's motion axis
    ``S[i]`` in world coordinates about the world origin."""
    n = q.shape[0]
    R_FM = np.empty((3, 3))
    R_WF = np.empty((3, 3))
    R_WM = np.empty((3, 3))
    p_WF = np.empty(3)
    p_WM = np.empty(3)
    a_W = np.empty(3)
    for i in range(n):
        a = axis[i]
        k = parent[i]
        # X_WF = X_WP X_PF
        for r in range(3):
            for c in range(3):
                s = 0.0
                for m in range(3):
                    s += (R_WL[k, r, m] if k >= 0 else (1.0 if r == m else 0.0)) * R_PF[i, m, c]
                R_WF[r, c] = s
            s = p_WL[k, r] if k >= 0 else 0.0
            for m in range(3):
                s += (R_WL[k, r, m] if k >= 0 else (1.0 if r == m else 0.0)) * p_PF[i, m]
            p_WF[r] = s
        for r in range(3):
            a_W[r] = R_WF[r, 0] * a[0] + R_WF[r, 1] * a[1] + R_WF[r, 2] * a[2]
        if kind[i] == REVOLUTE:
            # Rodrigues: R = I cos q + (1 - cos q) a a^T + sin q [a]x
            cq, sq = math.cos(q[i]), math.sin(q[i])
            vq = 1.0 - cq
            R_FM[0, 0] = cq + vq * a[0] * a[0]
            R_FM[1, 1] = cq + vq * a[1] * a[1]
            R_FM[2, 2] = cq + vq * a[2] * a[2]
            R_FM[0, 1] = vq * a[0] * a[1] - sq * a[2]
            R_FM[1, 0] = vq * a[0] * a[1] + sq * a[2]
            R_FM[0, 2] = vq * a[0] * a[2] + sq * a[1]
            R_FM[2, 0] = vq * a[0] * a[2] - sq * a[1]
            R_FM[1, 2] = vq * a[1] * a[2] - sq * a[0]
            R_FM[2, 1] = vq * a[1] * a[2] + sq * a[0]
            for r in range(3):
                for c in range(3):
                    R_WM[r, c] = (
                        R_WF[r, 0] * R_FM[0, c] + R_WF[r, 1] * R_FM[1, c] + R_WF[r, 2] * R_FM[2, c]
                    )
                p_WM[r] = p_WF[r]
            S[i, 0], S[i, 1], S[i, 2] = a_W[0], a_W[1], a_W[2]
            S[i, 3] = p_WF[1] * a_W[2] - p_WF[2] * a_W[1]
            S[i, 4] = p_WF[2] * a_W[0] - p_WF[0] * a_W[2]
            S[i, 5] = p_WF[0] * a_W[1] - p_WF[1] * a_W[0]
        else:
            for r in range(3):
                for c in range(3):
                    R_WM[r, c] = R_WF[r, c]
                p_WM[r] = p_WF[r] + a_W[r] * q[i]
            S[i, 0] = S[i, 1] = S[i, 2] = 0.0
            S[i, 3], S[i, 4], S[i, 5] = a_W[0], a_W[1], a_W[2]
        # X_WL = X_WM X_ML
        for r in range(3):
            for c in range(3):
                R_WL[i, r, c] = (
                    R_WM[r, 0] * R_ML[i, 0, c]
                    + R_WM[r, 1] * R_ML[i, 1, c]
                    + R_WM[r, 2] * R_ML[i, 2, c]
                )
            p_WL[i, r] = (
                p_WM[r]
                + R_WM[r, 0] * p_ML[i, 0]
                + R_WM[r, 1] * p_ML[i, 1]
                + R_WM[r, 2] * p_ML[i, 2]
            )


@njit(cache=True)
def frame_pose(R_WL, p_WL, link, R_LE, p_LE, R_WE, p_WE):
    """The pose of a frame ``E`` fixed in link ``link`` at ``X_LE``."""
    for r in range(3):
        for c in range(3):
            R_WE[r, c] = (
                R_WL[link, r, 0] * R_LE[0, c]
                + R_WL[link, r, 1] * R_LE[1, c]
                + R_WL[link, r, 2] * R_LE[2, c]
            )
        p_WE[r] = (
            p_WL[link, r]
            + R_WL[link, r, 0] * p_LE[0]
            + R_WL[link, r, 1] * p_LE[1]
            + R_WL[link, r, 2] * p_LE[2]
        )


@njit(cache=True)
def point_jacobian(S, chain, p_WE, J):
    """``J`` (6 x n): the spatial velocity ``[w; v]`` of a frame at ``p_WE`` moving with a
    link whose ancestors (itself included) are ``chain[j] != 0``."""
    n = S.shape[0]
    for j in range(n):
        if chain[j]:
            w0, w1, w2 = S[j, 0], S[j, 1], S[j, 2]
            J[0, j], J[1, j], J[2, j] = w0, w1, w2
            # v_E = v_O + w x p_WE
            J[3, j] = S[j, 3] + w1 * p_WE[2] - w2 * p_WE[1]
            J[4, j] = S[j, 4] + w2 * p_WE[0] - w0 * p_WE[2]
            J[5, j] = S[j, 5] + w0 * p_WE[1] - w1 * p_WE[0]
        else:
            for r in range(6):
                J[r, j] = 0.0


@njit(cache=True)
def _inertia_world(R, p, mass, com, I_cm, c_W, I_O):
    """A link's centre of mass ``c_W`` and rotational inertia ``I_O`` about the world
    origin, in world coordinates."""
    for r in range(3):
        c_W[r] = p[r] + R[r, 0] * com[0] + R[r, 1] * com[1] + R[r, 2] * com[2]
    cc = c_W[0] * c_W[0] + c_W[1] * c_W[1] + c_W[2] * c_W[2]
    for r in range(3):
        for c in range(3):
            s = 0.0
            for a in range(3):
                t = 0.0
                for b in range(3):
                    t += I_cm[a, b] * R[c, b]
                s += R[r, a] * t
            I_O[r, c] = s + mass * ((cc if r == c else 0.0) - c_W[r] * c_W[c])


@njit(cache=True)
def _apply_inertia(mass, c_W, I_O, V, out):
    """``out = I V`` for the spatial inertia ``(mass, c_W, I_O)`` about the world origin."""
    w0, w1, w2, v0, v1, v2 = V[0], V[1], V[2], V[3], V[4], V[5]
    c0, c1, c2 = c_W[0], c_W[1], c_W[2]
    # [I_O w + m c x v; m v - m c x w]
    out[0] = I_O[0, 0] * w0 + I_O[0, 1] * w1 + I_O[0, 2] * w2 + mass * (c1 * v2 - c2 * v1)
    out[1] = I_O[1, 0] * w0 + I_O[1, 1] * w1 + I_O[1, 2] * w2 + mass * (c2 * v0 - c0 * v2)
    out[2] = I_O[2, 0] * w0 + I_O[2, 1] * w1 + I_O[2, 2] * w2 + mass * (c0 * v1 - c1 * v0)
    out[3] = mass * (v0 - (c1 * w2 - c2 * w1))
    out[4] = mass * (v1 - (c2 * w0 - c0 * w2))
    out[5] = mass * (v2 - (c0 * w1 - c1 * w0))


@njit(cache=True)
def inverse_dynamics(R_WL, p_WL, S, parent, mass, com, I_cm, v, vdot, gravity, tau):
    """``tau = M(q) vdot + C(q, v) v - tau_g(q)`` (recursive Newton-Euler) at the poses and
    axes of :func:`link_poses`; ``gravity`` is the world's acceleration of gravity (zeros:
    no gravity term)."""
    n = v.shape[0]
    V = np.zeros((n, 6))
    A = np.zeros((n, 6))
    F = np.zeros((n, 6))
    c_W = np.empty(3)
    I_O = np.empty((3, 3))
    h = np.empty(6)
    f = np.empty(6)
    for i in range(n):
        k = parent[i]
        for r in range(6):
            s = S[i, r]
            V[i, r] = (V[k, r] if k >= 0 else 0.0) + s * v[i]
            # The world's base accelerates at -g: gravity as an inertial force.
            a0 = A[k, r] if k >= 0 else (-gravity[r - 3] if r >= 3 else 0.0)
            A[i, r] = a0 + s * vdot[i]
        # + V_i x (S_i v_i)  (motion cross product)
        sv = S[i] * v[i]
        w0, w1, w2, u0, u1, u2 = V[i, 0], V[i, 1], V[i, 2], V[i, 3], V[i, 4], V[i, 5]
        A[i, 0] += w1 * sv[2] - w2 * sv[1]
        A[i, 1] += w2 * sv[0] - w0 * sv[2]
        A[i, 2] += w0 * sv[1] - w1 * sv[0]
        A[i, 3] += w1 * sv[5] - w2 * sv[4] + u1 * sv[2] - u2 * sv[1]
        A[i, 4] += w2 * sv[3] - w0 * sv[5] + u2 * sv[0] - u0 * sv[2]
        A[i, 5] += w0 * sv[4] - w1 * sv[3] + u0 * sv[1] - u1 * sv[0]
        _inertia_world(R_WL[i], p_WL[i], mass[i], com[i], I_cm[i], c_W, I_O)
        _apply_inertia(mass[i], c_W, I_O, A[i], f)
        _apply_inertia(mass[i], c_W, I_O, V[i], h)
        # F = I A + V x* (I V): [w x h_ang + u x h_lin; w x h_lin]
        F[i, 0] = f[0] + w1 * h[2] - w2 * h[1] + u1 * h[5] - u2 * h[4]
        F[i, 1] = f[1] + w2 * h[0] - w0 * h[2] + u2 * h[3] - u0 * h[5]
        F[i, 2] = f[2] + w0 * h[1] - w1 * h[0] + u0 * h[4] - u1 * h[3]
        F[i, 3] = f[3] + w1 * h[5] - w2 * h[4]
        F[i, 4] = f[4] + w2 * h[3] - w0 * h[5]
        F[i, 5] = f[5] + w0 * h[4] - w1 * h[3]
    for i in range(n - 1, -1, -1):
        s = 0.0
        for r in range(6):
            s += S[i, r] * F[i, r]
        tau[i] = s
        k = parent[i]
        if k >= 0:
            for r in range(6):
                F[k, r] += F[i, r]


@njit(cache=True)
def mass_matrix(R_WL, p_WL, S, parent, mass, com, I_cm, reflected, M):
    """``M(q)`` (composite rigid bodies) at the poses and axes of :func:`link_poses`, plus
    each joint's reflected rotor inertia on the diagonal."""
    n = S.shape[0]
    # Composite spatial inertias as 6 x 6 matrices about the world origin.
    Ic = np.zeros((n, 6, 6))
    c_W = np.empty(3)
    I_O = np.empty((3, 3))
    for i in range(n):
        _inertia_world(R_WL[i], p_WL[i], mass[i], com[i], I_cm[i], c_W, I_O)
        m = mass[i]
        for r in range(3):
            for c in range(3):
                Ic[i, r, c] = I_O[r, c]
            Ic[i, 3 + r, 3 + r] = m
        # m [c]x top right, its transpose bottom left
        Ic[i, 0, 4], Ic[i, 0, 5] = -m * c_W[2], m * c_W[1]
        Ic[i, 1, 3], Ic[i, 1, 5] = m * c_W[2], -m * c_W[0]
        Ic[i, 2, 3], Ic[i, 2, 4] = -m * c_W[1], m * c_W[0]
        for r in range(3):
            for c in range(3):
                Ic[i, 3 + c, r] = Ic[i, r, 3 + c]
    for i in range(n - 1, -1, -1):
        k = parent[i]
        if k >= 0:
            for r in range(6):
                for c in range(6):
                    Ic[k, r, c] += Ic[i, r, c]
    f = np.empty(6)
    for i in range(n):
        for r in range(6):
            s = 0.0
            for c in range(6):
                s += Ic[i, r, c] * S[i, c]
            f[r] = s
        j = i
        while j >= 0:
            s = 0.0
            for r in range(6):
                s += S[j, r] * f[r]
            M[i, j] = s
            M[j, i] = s
            j = parent[j]
        M[i, i] += reflected[i]


@njit(cache=True)
def quaternion_wxyz(R, out):
    """The unit quaternion ``[w, x, y, z]`` (``w >= 0``) of rotation matrix ``R``, by the
    algorithm of Drake's ``RotationMatrix::ToQuaternion``."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr >= R[0, 0] and tr >= R[1, 1] and tr >= R[2, 2]:
        w = 1.0 + tr
        x = R[2, 1] - R[1, 2]
        y = R[0, 2] - R[2, 0]
        z = R[1, 0] - R[0, 1]
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        w = R[2, 1] - R[1, 2]
        x = 1.0 - (tr - 2.0 * R[0, 0])
        y = R[0, 1] + R[1, 0]
        z = R[0, 2] + R[2, 0]
    elif R[1, 1] >= R[2, 2]:
        w = R[0, 2] - R[2, 0]
        x = R[0, 1] + R[1, 0]
        y = 1.0 - (tr - 2.0 * R[1, 1])
        z = R[1, 2] + R[2, 1]
    else:
        w = R[1, 0] - R[0, 1]
        x = R[0, 2] + R[2, 0]
        y = R[1, 2] + R[2, 1]
        z = 1.0 - (tr - 2.0 * R[2, 2])
    scale = (-1.0 if w < 0.0 else 1.0) / math.sqrt(w * w + x * x + y * y + z * z)
    out[0], out[1], out[2], out[3] = w * scale, x * scale, y * scale, z * scale


@njit(cache=True)
def arm_terms(
    q,
    v,
    parent,
    kind,
    axis,
    R_PF,
    p_PF,
    R_ML,
    p_ML,
    mass,
    com,
    I_cm,
    chain,
    ee_link,
    R_LE,
    p_LE,
    gravity,
    R_WL,
    p_WL,
    S,
    pose,
    J,
    V,
    comp,
):
    """What the impedance controller needs at state ``(q, v)``, in one call: the end
    effector's ``pose = [p_WE, q_WE]``, its Jacobian ``J`` (6 x n), its spatial velocity
    ``V = J v`` and ``comp = C(q, v) v - tau_g(q)``. ``R_WL``, ``p_WL``, ``S`` are scratch
    (the link poses and axes, left filled)."""
    n = q.shape[0]
    link_poses(q, parent, kind, axis, R_PF, p_PF, R_ML, p_ML, R_WL, p_WL, S)
    R_WE = np.empty((3, 3))
    p_WE = np.empty(3)
    frame_pose(R_WL, p_WL, ee_link, R_LE, p_LE, R_WE, p_WE)
    pose[0], pose[1], pose[2] = p_WE[0], p_WE[1], p_WE[2]
    quaternion_wxyz(R_WE, pose[3:])
    point_jacobian(S, chain, p_WE, J)
    for r in range(6):
        s = 0.0
        for j in range(n):
            s += J[r, j] * v[j]
        V[r] = s
    inverse_dynamics(R_WL, p_WL, S, parent, mass, com, I_cm, v, np.zeros(n), gravity, comp)
