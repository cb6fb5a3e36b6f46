"""The Levenberg-Marquardt polish of the flow's position network (imports torch): the
paper's ``Q1`` written as iteratively reweighted least squares, after the Adam loop of
``_train`` has slowed down."""

from __future__ import annotations

import math
import time

import torch

from drake_teleop.mappings.flow._net import _flow
from drake_teleop.mappings.flow._objective import (
    _TINY,
    _flat,
)


def _lm_polish(prob, couplings, log_alpha, S, xs, tol, deadline, iters=30):
    """Levenberg-Marquardt on Q1 written as reweighted least squares, samples held fixed.

    Each outer iteration weights every norm term by ``1/||e||`` (IRLS), so the Gauss-Newton
    model's minimiser is that of the mean of norms the paper optimises. Runs at most
    ``iters`` outer iterations (one residual Jacobian each, up to 8 damped solves) and
    returns ``(position error, outer iterations run)``."""
    params = _flat(couplings) + [log_alpha]
    shapes = [p.shape for p in params]
    sizes = [p.numel() for p in params]
    theta = torch.cat([p.detach().reshape(-1) for p in params])
    N, lam1 = prob.N, prob.lambdas[0]
    X = torch.cat([prob.An, xs], 0)

    def unflat(th):
        out, i = [], 0
        for sh, n in zip(shapes, sizes, strict=True):
            out.append(th[i : i + n].reshape(sh))
            i += n
        return out

    def coupling_params(th):
        ps = unflat(th)
        cp, it = [], iter(ps[:-1])
        for layers in couplings:
            cp.append([(next(it), next(it)) for _ in layers])
        return cp, ps[-1]

    def terms(th, X=X):
        cp, la = coupling_params(th)
        y, J = _flow(torch, cp, S, X, with_jac=True)
        e = (y[:N] - prob.Bn) * prob.spread
        dJ = (J[N:] - torch.exp(la) * prob.eye).reshape(len(X) - N, -1)
        return e, dJ

    # Each residual depends on one point only, so per-point Jacobians (vmap over points of
    # a one-point jacrev) cost a few hundred tiny backward passes instead of one full
    # backward per residual.
    def point_e(th, x, b):
        cp, _ = coupling_params(th)
        return (_flow(torch, cp, S, x[None])[0] - b) * prob.spread

    def point_dJ(th, x):
        cp, la = coupling_params(th)
        J = _flow(torch, cp, S, x[None], with_jac=True)[1][0]
        return (J - torch.exp(la) * prob.eye).reshape(-1)

    jac_e = torch.func.vmap(torch.func.jacrev(point_e), in_dims=(None, 0, 0))
    jac_dJ = torch.func.vmap(torch.func.jacrev(point_dJ), in_dims=(None, 0))

    def objective(e, dJ):
        en = torch.sqrt((e * e).sum(1) + _TINY)
        pn = torch.sqrt((dJ * dJ).sum(1) + _TINY)
        return float(en.mean() + lam1 * pn.mean()), float(en.mean())

    with torch.no_grad():
        e, dJ = terms(theta)
    q, err = objective(e, dJ)
    mu = 1e-3
    done = 0
    for _ in range(iters):
        if err <= tol or time.perf_counter() > deadline:
            break
        done += 1
        with torch.no_grad():
            # IRLS weights: sum ||e||^2 / ||e_old|| has the gradient of sum ||e|| at e_old.
            floor = 0.05 * tol
            we = 1.0 / torch.sqrt(torch.sqrt((e * e).sum(1)).clamp_min(floor) * N)
            wp = math.sqrt(lam1) / torch.sqrt(
                torch.sqrt((dJ * dJ).sum(1)).clamp_min(1e-6) * len(xs)
            )

        r = torch.cat([(e * we[:, None]).reshape(-1), (dJ * wp[:, None]).reshape(-1)])
        P = len(theta)
        Jr = torch.cat(
            [
                (jac_e(theta, prob.An, prob.Bn) * we[:, None, None]).reshape(-1, P),
                (jac_dJ(theta, xs) * wp[:, None, None]).reshape(-1, P),
            ]
        )
        m, n = Jr.shape
        # Form the Gram matrix once for all damping tries (same values as forming it in each).
        G = Jr @ Jr.T if m < n else Jr.T @ Jr
        eye = torch.eye(len(G), dtype=torch.float64)
        improved = False
        for _ in range(8):
            if m < n:
                step = -Jr.T @ torch.linalg.solve(G + mu * eye, r)
            else:
                step = -torch.linalg.solve(G + mu * eye, Jr.T @ r)
            cand = theta + step
            with torch.no_grad():
                e2, dJ2 = terms(cand)
            q2, err2 = objective(e2, dJ2)
            if math.isfinite(q2) and q2 < q:
                theta, e, dJ, q, err = cand, e2, dJ2, q2, err2
                mu = max(mu / 3.0, 1e-9)
                improved = True
                break
            mu *= 4.0
        if not improved:
            break
    with torch.no_grad():
        for p, v in zip(params, unflat(theta), strict=True):
            p.copy_(v)
    return err, done
