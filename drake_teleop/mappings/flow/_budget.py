"""The wall-clock budget of :meth:`FlowMapping.fit` (``max_seconds``) covers the whole call.

Measured on the 2-core development machine, a process's first fit spent ~1.4 s importing
torch, ~2.4 s more in its first ``torch.optim.Adam`` (which imports ``torch._dynamo``) and
~0.4 s loading the evaluation kernels (numba's on-disk cache) for its fit report, before
and after the training loop that the budget used to cover alone: ``max_seconds=1e-9`` took
2.7 s. Here the imports and the kernels' loading run in a thread of their own, which the
fit waits for only until its deadline: when the budget runs out first, the fit returns its
starting point (the identity flow of its seed, or ``initial``), not converged, without
waiting for torch; the thread finishes the imports in the background for the next fit.

Kept free of torch: loading or evaluating a mapping never imports it.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from drake_teleop.mappings.flow._net import (
    _report,
    _warn_not_converged,
)

#: The preparation thread (one per process) and what it left: the training function, or
#: the exception it raised.
_state: dict = {"thread": None, "train": None, "error": None}


def _prepare(warm) -> None:
    try:
        from drake_teleop.mappings.flow import _train

        _train.warm_up()
        warm()
        _state["train"] = _train.train
    except BaseException as e:  # re-raised in the fitting thread
        _state["error"] = e


def trainer(deadline: float, warm):
    """``_train.train`` once torch, its optimiser and the evaluation kernels are loaded,
    or ``None`` if ``deadline`` (a ``time.perf_counter()`` instant) comes first.

    Args:
        deadline: when the fit's budget runs out.
        warm: called once in the thread after the imports (evaluates a mapping, so that
            numba's kernels are loaded before the fit's report needs them).
    """
    if _state["train"] is not None:
        return _state["train"]
    thread = _state["thread"]
    if thread is None:
        _state["error"] = None
        thread = threading.Thread(
            target=_prepare, args=(warm,), name="FlowMapping.fit imports", daemon=True
        )
        _state["thread"] = thread
        thread.start()
    thread.join(max(0.0, deadline - time.perf_counter()))
    if thread.is_alive():
        return None
    if _state["error"] is not None:
        _state["thread"] = None  # a later fit tries again
        raise _state["error"]
    return _state["train"]


def _init_layers(rng, sizes, first_spread: float) -> list:
    """NumPy twin of ``_objective._init_mlp`` (other random numbers, same distributions):
    the last layer zero, so the network is the constant 0."""
    layers = []
    for j in range(len(sizes) - 1):
        n_in, n_out = sizes[j], sizes[j + 1]
        if j == len(sizes) - 2:
            W, b = np.zeros((n_out, n_in)), np.zeros(n_out)
        elif j == 0:
            W = rng.standard_normal((n_out, n_in)) * first_spread
            b = (rng.random(n_out) * 2 - 1) * first_spread
        else:
            W, b = rng.standard_normal((n_out, n_in)) / np.sqrt(n_in), np.zeros(n_out)
        layers.append((W, b))
    return layers


def starting_point(cls, local, remote, options: dict):
    """The mapping a fit starts from, built without torch: ``options["initial"]``'s
    networks and normalisation, or the identity flow (zero last layers) on the local
    data's centre and spread with the data's mean offset, as ``_objective._Problem``."""
    initial = options["initial"]
    D = local.dim
    if initial is not None:
        return cls(
            D,
            initial._couplings,
            initial._orientation,
            initial._center,
            initial._spread,
            initial._offset,
            initial._alpha,
            initial._S,
        )
    A, B = local.positions, remote.positions
    cov = np.atleast_2d(np.cov(A.T, bias=True)) if len(A) > 1 else np.eye(D)
    spread = float(max(np.sqrt(np.trace(cov) / D), 1e-3))
    rng = np.random.default_rng(int(options["seed"]))
    hidden = [options["hidden_units"]] * options["coupling_hidden_layers"]
    couplings = [
        _init_layers(rng, [D - 1, *hidden, 2], 1.0) for _ in range(options["coupling_layers"])
    ]
    ori_hidden = [options["orientation_units"]] * options["orientation_hidden_layers"]
    ori = _init_layers(rng, [D, *ori_hidden, 1 if D == 2 else 3], 1.0)
    return cls(
        D, couplings, ori, A.mean(0), spread, B.mean(0) - A.mean(0), 1.0, options["scale_bound"]
    )


def out_of_time(cls, local, remote, t0: float, options: dict):
    """The starting point, reported not converged: the budget ran out before training."""
    mapping = starting_point(cls, local, remote, options)
    # NumPy's vectorised evaluation for the report: numba's kernels may still be loading.
    mapping.compiled_batch_limit = -1
    try:
        extra = {"adam_steps": 0, "lm_polishes": 0, "lm_iterations": 0, "alpha": mapping._alpha}
        report = _report(mapping, local, remote, t0, False, 0, extra)
    finally:
        del mapping.compiled_batch_limit
    mapping._fit_report = report
    _warn_not_converged(
        report,
        f"stopped at max_seconds={options['max_seconds']:g} before training started",
        options["position_tolerance"],
        options["orientation_tolerance"],
    )
    return mapping
