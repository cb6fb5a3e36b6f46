"""Training of :class:`~drake_teleop.mappings.flow.mapping.FlowMapping` (imports torch).

Kept apart from ``mapping.py`` so that loading and evaluating a mapping never imports torch.
The objective is in ``_objective``, the Levenberg-Marquardt polish in ``_polish``.

Training minimises the paper's ``Q = Q1 + Q2``::

    Q1 = mean_i ||phi_x(x_i) - x'_i|| + lambda1 mean_s ||J(x_s) - alpha I||_F
    Q2 = sum_i w_i d(g(x_i) q_i, q'_i) / sum_i w_i + lambda2 mean_s d(g(x_s), 1)
         + lambda3 mean_n w_n^2

(``w_i`` the poses' ``orientation_weights``: 1 for every point unless some are via-points
with a free orientation, weight 0; the paper's plain mean is the all-ones case)

with ``x_s ~ N(mu_A, 3 Sigma_A)`` redrawn every step and ``alpha = exp(log_alpha) > 0``
trainable. Why it trains in seconds rather than the paper's hours:

* the Jacobian is propagated in closed form through the layers together with the points
  (forward-mode through the tiny MLPs), so the penalty costs one extra batch, not a
  ``vmap(jacrev)``;
* both networks start as the identity (zero last layers) on coordinates normalised by the
  local data's centre and spread, with the mean offset of the data added back;
* Adam whose learning rate halves on plateaus, then a Levenberg-Marquardt polish of the
  position flow on the same objective written as iteratively reweighted least squares
  (the mean of norms is a sum of squares with weights ``1 / ||e||``), which halved the
  training time for N_s = 10 on the toy scene (BENCHMARKS.md);
* float64 throughout (the networks are tiny, so it costs little and the polish needs it);
* one torch thread while fitting (restored afterwards): with torch's default of one
  thread per core a step was 12-90x slower on a busy 2-core machine.

Training is deterministic for a seed. ``max_steps`` (Adam steps plus Levenberg-Marquardt
iterations) is a budget that gives the same result on any load; ``max_seconds`` is a
wall-clock safety net.
"""

from __future__ import annotations

import math
import time

import torch

from drake_teleop.mappings.flow._net import (
    _report,
    _warn_not_converged,
)
from drake_teleop.mappings.flow._objective import (
    _flat,
    _init_mlp,
    _Problem,
)
from drake_teleop.mappings.flow._polish import _lm_polish
from drake_teleop.mappings.flow._torch import torch_parameters

#: Polish once the position learning rate has dropped by this factor (measured: see BENCHMARKS.md).
_POLISH_AFTER = 4
#: Outer iterations of one Levenberg-Marquardt polish, at most.
_LM_ITERS = 30
#: Adam steps without a 0.5 % gain before a part's learning rate halves.
_PATIENCE = 150
#: Spread of the first-layer weights and biases of the coupling MLPs (normalised units).
_FIRST_SPREAD = 1.0


def warm_up() -> None:
    """Import what the first optimiser imports (``torch._dynamo``, ~2.4 s measured), so a
    fit's budget is not spent there (``_budget`` runs this in a thread)."""
    torch.optim.Adam([torch.zeros(1, dtype=torch.float64, requires_grad=True)])


def train(cls, local, remote, **options):
    """Fit a ``cls`` (FlowMapping) on one torch thread; ``options`` are ``_train``'s."""
    # The networks are tiny: intra-op threads only add synchronisation, and on a busy
    # machine a thread waiting for a descheduled sibling made a step 12-90x slower (2
    # threads on 2 busy cores; BENCHMARKS.md). One thread also keeps the arithmetic, hence
    # the fit for a seed, independent of the machine's core count.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _train(cls, local, remote, **options)
    finally:
        torch.set_num_threads(threads)


def _train(
    cls,
    local,
    remote,
    *,
    coupling_layers,
    hidden_units,
    lambdas,
    jacobian_samples,
    position_tolerance,
    orientation_tolerance,
    max_seconds,
    max_steps,
    seed,
    progress,
    coupling_hidden_layers,
    orientation_hidden_layers,
    orientation_units,
    scale_bound,
    learning_rate,
    polish,
    callback,
    initial=None,
    t0=None,
):
    # t0: when the fit was called; the budget covers its checks and imports too.
    t0 = time.perf_counter() if t0 is None else t0
    deadline = t0 + max_seconds
    gen = torch.Generator().manual_seed(int(seed))
    D = local.dim
    prob = _Problem(local, remote, lambdas, jacobian_samples, gen, initial)
    couplings = [
        _init_mlp(gen, [D - 1] + [hidden_units] * coupling_hidden_layers + [2], _FIRST_SPREAD)
        for _ in range(coupling_layers)
    ]
    ori = _init_mlp(
        gen, [D] + [orientation_units] * orientation_hidden_layers + [1 if D == 2 else 3], 1.0
    )
    log_alpha = torch.zeros((), dtype=torch.float64, requires_grad=True)
    if initial is not None:
        # Fine-tune: start from the given mapping's weights (same shapes checked by fit).
        cp, op = torch_parameters(initial)
        with torch.no_grad():
            for layers, init_layers in zip(couplings + [ori], cp + [op], strict=True):
                for (W, b), (W0, b0) in zip(layers, init_layers, strict=True):
                    W.copy_(W0)
                    b.copy_(b0)
            log_alpha.fill_(math.log(initial._alpha))
    S = float(scale_bound)
    opt_p = torch.optim.Adam(_flat(couplings) + [log_alpha], lr=learning_rate)
    opt_o = torch.optim.Adam(_flat([ori]), lr=learning_rate)

    def snapshot():
        return (
            [
                [(W.detach().numpy().copy(), b.detach().numpy().copy()) for W, b in layers]
                for layers in couplings
            ],
            [(W.detach().numpy().copy(), b.detach().numpy().copy()) for W, b in ori],
            float(torch.exp(log_alpha.detach())),
        )

    def build(snap, report=None):
        cp, op, alpha = snap
        return cls(D, cp, op, prob.center, prob.spread, prob.offset, alpha, S, fit_report=report)

    pos_done = ori_done = False
    best = (math.inf, None)
    step = 0
    why = None
    extra = {
        "adam_steps": 0,
        "lm_polishes": 0,
        "lm_iterations": 0,
        "lambdas": list(lambdas),
        "hidden_units": hidden_units,
        "coupling_hidden_layers": coupling_hidden_layers,
        "orientation_hidden_layers": orientation_hidden_layers,
        "orientation_units": orientation_units,
    }
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(desc="FlowMapping.fit", unit="step", leave=False)
    pos_err = ori_err = math.inf
    # Learning-rate schedule: halve on a plateau of the part's error; after a plateau of the
    # position error at a low rate, polish it with Levenberg-Marquardt.
    plateau = {"pos": (math.inf, 0), "ori": (math.inf, 0)}
    patience = _PATIENCE
    lr_floor = learning_rate / 64
    try:
        while True:
            xs = prob.samples()
            if not pos_done:
                opt_p.zero_grad()
                loss_p, e_p = prob.position_loss(couplings, log_alpha, S, xs)
                pos_err = float(e_p.detach())
            if not ori_done:
                opt_o.zero_grad()
                loss_o, e_o = prob.orientation_loss(ori, xs)
                ori_err = float(e_o.detach())
            pos_done = pos_done or pos_err <= position_tolerance
            ori_done = ori_done or ori_err <= orientation_tolerance
            score = max(pos_err / position_tolerance, ori_err / orientation_tolerance)
            if score < best[0]:
                best = (score, snapshot())
            if callback is not None:
                callback(step, pos_err, ori_err)
            if bar is not None:
                bar.update(1)
                if step % 10 == 0:
                    bar.set_postfix(pos_mm=f"{pos_err * 1e3:.3f}", ori_rad=f"{ori_err:.4f}")
            if pos_done and ori_done:
                break
            if max_steps is not None and step + extra["lm_iterations"] >= max_steps:
                why = f"stopped at max_steps={max_steps}"
                break
            if time.perf_counter() > deadline:
                why = f"stopped at max_seconds={max_seconds:g}"
                break
            polished = False
            for key, opt, err, done in (
                ("pos", opt_p, pos_err, pos_done),
                ("ori", opt_o, ori_err, ori_done),
            ):
                if done:
                    continue
                b_err, since = plateau[key]
                if err < 0.995 * b_err:
                    plateau[key] = (err, 0)
                    continue
                plateau[key] = (b_err, since + 1)
                if since + 1 >= patience:
                    plateau[key] = (err, 0)
                    lr = opt.param_groups[0]["lr"]
                    if key == "pos" and polish and lr <= learning_rate / _POLISH_AFTER:
                        # The polish's iterations count against max_steps too, after
                        # this pass of the loop (the check above leaves at least that).
                        left = _LM_ITERS
                        if max_steps is not None:
                            left = min(left, max_steps - step - extra["lm_iterations"] - 1)
                        if left > 0:
                            _, done = _lm_polish(
                                prob,
                                couplings,
                                log_alpha,
                                S,
                                xs,
                                position_tolerance,
                                deadline,
                                left,
                            )
                            extra["lm_polishes"] += 1
                            extra["lm_iterations"] += done
                            polished = True
                    for group in opt.param_groups:
                        group["lr"] = max(lr / 2, lr_floor)
            total = (0 if pos_done or polished else loss_p) + (0 if ori_done else loss_o)
            if torch.is_tensor(total):
                total.backward()
            if not (pos_done or polished):
                opt_p.step()
            if not ori_done:
                opt_o.step()
            step += 1
    except KeyboardInterrupt:
        why = "was interrupted"
    finally:
        if bar is not None:
            bar.close()
    extra["adam_steps"] = step
    extra["alpha"] = best[1][2] if best[1] is not None else 1.0
    mapping = build(best[1] if best[1] is not None else snapshot())
    report = _report(mapping, local, remote, t0, False, step + extra["lm_iterations"], extra)
    report.converged = (
        why is None
        and report.position_error_m <= position_tolerance
        and report.orientation_error_rad <= orientation_tolerance
    )
    mapping._fit_report = report
    if not report.converged:
        _warn_not_converged(
            report, why or "did not reach the tolerances", position_tolerance, orientation_tolerance
        )
    return mapping
