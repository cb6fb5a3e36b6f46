"""Compiled (numba) evaluation of the flow mapping's networks: the fast inference path.

All MLPs (the K coupling networks, then the orientation network) are packed into one flat
float64 vector. Layer ``l`` has an ``nout[l] x nin[l]`` row-major weight at ``flat[wo[l]:]``
and a bias at ``flat[bo[l]:]``; MLP ``m`` is layers ``lstart[m] .. lstart[m+1] - 1``, tanh
on all but its last layer. Derivatives are forward mode: a tangent matrix ``T`` (D x k)
rides along with each point, so ``k = D`` with ``T = I`` gives the Jacobian and ``k = 1``
with ``T = v`` gives ``J v``. The arithmetic is that of ``flow._flow`` / ``flow._mlp``, in
another summation order (agreement to rounding is tested).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def pack(mlps):
    """``(flat, wo, bo, nin, nout, lstart, maxw)`` of a list of MLPs (lists of ``(W, b)``)."""
    chunks, wo, bo, nin, nout, lstart = [], [], [], [], [], [0]
    pos = 0
    for layers in mlps:
        for W, b in layers:
            wo.append(pos)
            chunks.append(np.ravel(W))
            pos += W.size
            bo.append(pos)
            chunks.append(np.ravel(b))
            pos += b.size
            nout.append(W.shape[0])
            nin.append(W.shape[1])
        lstart.append(lstart[-1] + len(layers))
    ints = [np.asarray(a, dtype=np.int64) for a in (wo, bo, nin, nout, lstart)]
    return (
        np.ascontiguousarray(np.concatenate(chunks), dtype=np.float64),
        *ints,
        int(max(max(nin), max(nout))),
    )


@njit(cache=True)
def _mlp(flat, wo, bo, nin, nout, l0, l1, H, TT, k):
    """Run layers l0..l1-1 on ``H[0, :nin[l0]]`` (tangents ``TT[0]``); returns the buffer
    index holding the output (and its tangents)."""
    cur = 0
    for l in range(l0, l1):
        ni = nin[l]
        no = nout[l]
        w0 = wo[l]
        b0 = bo[l]
        nxt = 1 - cur
        last = l == l1 - 1
        for o in range(no):
            z = flat[b0 + o]
            row = w0 + o * ni
            for i in range(ni):
                z += flat[row + i] * H[cur, i]
            if last:
                H[nxt, o] = z
                d = 1.0
            else:
                hz = math.tanh(z)
                H[nxt, o] = hz
                d = 1.0 - hz * hz
            for c in range(k):
                s = 0.0
                for i in range(ni):
                    s += flat[row + i] * TT[cur, i, c]
                TT[nxt, o, c] = d * s
        cur = nxt
    return cur


@njit(cache=True)
def flow_forward(flat, wo, bo, nin, nout, lstart, n_coupling, S, maxw, X, T, Y, TY):
    """Normalised flow on points ``X`` (M, D) with tangents ``T`` (M, D, k) into ``Y``, ``TY``."""
    M, D = X.shape
    k = T.shape[2]
    H = np.empty((2, maxw))
    TT = np.zeros((2, maxw, max(k, 1)))
    x = np.empty(D)
    tx = np.empty((D, max(k, 1)))
    for m in range(M):
        for i in range(D):
            x[i] = X[m, i]
            for c in range(k):
                tx[i, c] = T[m, i, c]
        for kk in range(n_coupling):
            b = kk % D
            j = 0
            for i in range(D):
                if i != b:
                    H[0, j] = x[i]
                    for c in range(k):
                        TT[0, j, c] = tx[i, c]
                    j += 1
            r = _mlp(flat, wo, bo, nin, nout, lstart[kk], lstart[kk + 1], H, TT, k)
            th = math.tanh(H[r, 0] / S)
            es = math.exp(S * th)
            xb = x[b]
            x[b] = xb * es + H[r, 1]
            dsd = 1.0 - th * th
            for c in range(k):
                tx[b, c] = es * tx[b, c] + xb * es * dsd * TT[r, 0, c] + TT[r, 1, c]
        for i in range(D):
            Y[m, i] = x[i]
            for c in range(k):
                TY[m, i, c] = tx[i, c]


@njit(cache=True)
def flow_inverse(flat, wo, bo, nin, nout, lstart, n_coupling, S, maxw, Y, X):
    """Exact inverse of the normalised flow: layers in reverse, ``x_b = (y_b - t) e^-s``."""
    M, D = Y.shape
    H = np.empty((2, maxw))
    TT = np.zeros((2, maxw, 1))
    x = np.empty(D)
    for m in range(M):
        for i in range(D):
            x[i] = Y[m, i]
        for kk in range(n_coupling - 1, -1, -1):
            b = kk % D
            j = 0
            for i in range(D):
                if i != b:
                    H[0, j] = x[i]
                    j += 1
            r = _mlp(flat, wo, bo, nin, nout, lstart[kk], lstart[kk + 1], H, TT, 0)
            s = S * math.tanh(H[r, 0] / S)
            x[b] = (x[b] - H[r, 1]) * math.exp(-s)
        for i in range(D):
            X[m, i] = x[i]


@njit(cache=True)
def mlp_batch(flat, wo, bo, nin, nout, l0, l1, maxw, X, T, R, TR):
    """One MLP on rows of ``X`` (M, n_in) with tangents ``T`` (M, n_in, k)."""
    M, ni = X.shape
    k = T.shape[2]
    no = nout[l1 - 1]
    H = np.empty((2, maxw))
    TT = np.zeros((2, maxw, max(k, 1)))
    for m in range(M):
        for i in range(ni):
            H[0, i] = X[m, i]
            for c in range(k):
                TT[0, i, c] = T[m, i, c]
        r = _mlp(flat, wo, bo, nin, nout, l0, l1, H, TT, k)
        for o in range(no):
            R[m, o] = H[r, o]
            for c in range(k):
                TR[m, o, c] = TT[r, o, c]
