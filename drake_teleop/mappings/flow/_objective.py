"""The flow's training objective under torch: network initialisation, quaternion helpers
and :class:`_Problem` (the paper's ``Q1`` and ``Q2`` in normalised coordinates), shared by
the Adam loop (``_train``) and the Levenberg-Marquardt polish (``_polish``)."""

from __future__ import annotations

import math

import numpy as np
import torch

from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.flow._net import (
    _flow,
    _mlp,
)

_TINY = 1e-30


def _init_mlp(gen, sizes, first_spread):
    """tanh MLP weights: the first layer spreads its units over the normalised workspace,
    the last layer is zero so the network starts as a constant 0 (the identity map)."""
    layers = []
    for j in range(len(sizes) - 1):
        n_in, n_out = sizes[j], sizes[j + 1]
        if j == len(sizes) - 2:
            W = torch.zeros(n_out, n_in, dtype=torch.float64)
            b = torch.zeros(n_out, dtype=torch.float64)
        elif j == 0:
            W = torch.randn(n_out, n_in, generator=gen, dtype=torch.float64) * first_spread
            b = (torch.rand(n_out, generator=gen, dtype=torch.float64) * 2 - 1) * first_spread
        else:
            W = torch.randn(n_out, n_in, generator=gen, dtype=torch.float64) / math.sqrt(n_in)
            b = torch.zeros(n_out, dtype=torch.float64)
        layers.append((W.requires_grad_(), b.requires_grad_()))
    return layers


def _flat(layers_list):
    return [p for layers in layers_list for W, b in layers for p in (W, b)]


def _qmul(a, b):
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def _qexp(rho):
    n = torch.sqrt((rho * rho).sum(-1) + _TINY)
    return torch.cat([torch.cos(n)[:, None], rho * (torch.sin(n) / n)[:, None]], -1)


def _qdist(q):
    """Paper's d(q, 1) = ||log q|| (half the rotation angle), smooth away from 0."""
    nu = torch.sqrt((q[:, 1:] ** 2).sum(-1) + _TINY)
    return torch.atan2(nu, q[:, 0].abs())


class _Problem:
    """Tensors of one fit and the loss terms, in normalised coordinates."""

    def __init__(self, local, remote, lambdas, n_samples, gen, initial=None):
        A = local.positions
        B = remote.positions
        self.D = A.shape[1]
        self.N = len(A)
        cov = np.atleast_2d(np.cov(A.T, bias=True)) if self.N > 1 else np.eye(self.D)
        if initial is None:
            self.center = A.mean(0)
            # Scalar spread, so the normalisation is a similarity and J is unchanged by it.
            self.spread = float(max(np.sqrt(np.trace(cov) / self.D), 1e-3))
            self.offset = B.mean(0) - A.mean(0)
        else:
            # Fine-tuning: the weights only mean the same map in the same coordinates.
            self.center = initial._center.copy()
            self.spread = initial._spread
            self.offset = initial._offset.copy()
        self.An = torch.tensor((A - self.center) / self.spread)
        self.Bn = torch.tensor((B - self.center - self.offset) / self.spread)
        # Sampling covariance 3 Sigma_A, regularised so a degenerate data set (collinear
        # points) still spreads samples in every direction.
        cov_n = cov / self.spread**2 + 1e-2 * np.eye(self.D)
        self.L = torch.tensor(np.linalg.cholesky(3.0 * cov_n))
        self.n_samples = n_samples
        self.gen = gen
        self.lambdas = lambdas
        offsets = quat.multiply(remote.quaternions, quat.conjugate(local.quaternions))
        self.target_conj = torch.tensor(quat.conjugate(quat.canonical(offsets)))
        # Orientation weights (0: a via-point, whose orientation costs nothing); with none
        # weighted the orientation error is 0 and g only follows its identity prior.
        w = np.asarray(local.orientation_weights, dtype=float)
        # None: all weights 1, the plain mean (bit for bit the fit before weights existed).
        self.wq = None if (w == 1).all() else torch.tensor(w / w.sum() if w.sum() > 0 else w)
        self.eye = torch.eye(self.D, dtype=torch.float64)

    def samples(self):
        z = torch.randn(self.n_samples, self.D, generator=self.gen, dtype=torch.float64)
        return z @ self.L.T

    def rho(self, r):
        if self.D == 2:
            zero = torch.zeros_like(r[:, :1])
            return 0.5 * math.pi * torch.cat([zero, zero, r], 1)
        return 0.5 * math.pi * r

    def position_loss(self, couplings, log_alpha, S, xs):
        X = torch.cat([self.An, xs], 0)
        y, J = _flow(torch, couplings, S, X, with_jac=True)
        e = torch.sqrt(((y[: self.N] - self.Bn) ** 2).sum(1) + _TINY) * self.spread
        dJ = J[self.N :] - torch.exp(log_alpha) * self.eye
        pen = torch.sqrt((dJ * dJ).sum((1, 2)) + _TINY)
        err = e.mean()
        return err + self.lambdas[0] * pen.mean(), err

    def orientation_loss(self, ori, xs):
        X = torch.cat([self.An, xs], 0)
        g = _qexp(self.rho(_mlp(torch, ori, X)[0]))
        d = _qdist(_qmul(g[: self.N], self.target_conj))
        prior = _qdist(g[self.N :]).mean()
        l2 = torch.cat([W.reshape(-1) for W, _ in ori]).pow(2).mean()
        err = d.mean() if self.wq is None else (self.wq * d).sum()
        return err + self.lambdas[1] * prior + self.lambdas[2] * l2, 2.0 * err
