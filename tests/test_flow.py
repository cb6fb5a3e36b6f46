"""FlowMapping: closed-form derivatives against autograd, the NumPy path against torch,
files, interruption and reproducibility (the shared contract is in test_contract.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest
import torch
from test_contract import fit_errors

from drake_teleop.mappings import (
    FlowMapping,
    MappingFileError,
    MappingInputError,
    load_mapping,
)
from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.flow import _train
from drake_teleop.mappings.flow._torch import (
    torch_forward,
    torch_rotvec,
)
from drake_teleop.tasks.toy2d.scene import toy_poses

# The toy fit asks for the paper's K = 4 coupling layers explicitly, so the report's count
# is checked against what was asked for, not against a default copied from the code.
TOY_COUPLING_LAYERS = 4


def random_flow(dim: int, seed: int, layers: int = 4, hidden: int = 8, scale: float = 1.0):
    """A flow with random (not trained) weights: a strongly non-linear map to test maths on."""
    rng = np.random.default_rng(seed)

    def mlp(sizes):
        return [
            (rng.normal(scale=scale, size=(b, a)), rng.normal(scale=scale, size=b))
            for a, b in zip(sizes[:-1], sizes[1:], strict=True)
        ]

    couplings = [mlp([dim - 1, hidden, hidden, 2]) for _ in range(layers)]
    orientation = mlp([dim, hidden, hidden, 1 if dim == 2 else 3])
    return FlowMapping(
        dim,
        couplings,
        orientation,
        center=rng.normal(size=dim) * 0.1,
        spread=0.3,
        offset=rng.normal(size=dim) * 0.05,
        alpha=1.1,
    )


def points(dim, n, seed):
    return np.random.default_rng(seed).uniform(-0.2, 1.2, (n, dim))


@pytest.fixture(scope="module")
def toy_fit():
    local, remote, _ = toy_poses(1)
    # Converges in 418 steps (about 2 s on one core); max_seconds is only a safety net.
    return (
        local,
        remote,
        FlowMapping.fit(
            local,
            remote,
            coupling_layers=TOY_COUPLING_LAYERS,
            progress=False,
            max_steps=2000,
            max_seconds=600,
        ),
    )


@pytest.mark.parametrize("dim", [2, 3])
def test_analytic_jacobian_matches_autograd(dim):
    m = random_flow(dim, seed=dim)
    X = points(dim, 25, seed=1)
    J = m.jacobian(X)
    for x, Jx in zip(X, J, strict=True):
        Ja = torch.autograd.functional.jacobian(
            lambda t: torch_forward(m, t[None])[0], torch.tensor(x)
        )
        np.testing.assert_allclose(Jx, Ja.numpy(), rtol=1e-12, atol=1e-12)
    # The torch training path computes the same closed-form J.
    _, Jt = torch_forward(m, torch.tensor(X), with_jac=True)
    np.testing.assert_allclose(J, Jt.numpy(), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_angular_velocity_map_matches_differentiated_g(dim):
    m = random_flow(dim, seed=10 + dim)
    X = points(dim, 30, seed=2)
    _, g, _, W = m._derivatives(X)
    h = 1e-6
    for i in range(dim):
        e = np.zeros(dim)
        e[i] = h
        _, gp = m._pose(X + e)
        _, gm = m._pose(X - e)
        dg = (gp - gm) / (2 * h)
        w = 2.0 * quat.multiply(dg, quat.conjugate(g))[:, 1:]
        np.testing.assert_allclose(W[:, :, i], w, rtol=0, atol=1e-7)
    if dim == 2:
        np.testing.assert_array_equal(W[:, :2, :], 0.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_fused_forward_velocity_equals_jacobian_formula(dim):
    m = random_flow(dim, seed=20 + dim)
    rng = np.random.default_rng(3)
    X = points(dim, 40, seed=3)
    Q = quat.normalize(rng.normal(size=(40, 4))) if dim == 3 else quat.from_yaw(rng.normal(size=40))
    v = rng.normal(size=(40, dim))
    w = rng.normal(size=(40, 3))
    if dim == 2:
        w[:, :2] = 0
    v2, w2 = m.forward_velocity(X, Q, v, w)
    _, g, J, W = m._derivatives(X)
    np.testing.assert_allclose(v2, np.einsum("mij,mj->mi", J, v), rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        w2, quat.rotate(g, w) + np.einsum("mij,mj->mi", W, v), rtol=0, atol=1e-12
    )


@pytest.mark.parametrize("dim", [2, 3])
def test_determinant_positive_on_grid_even_for_wild_weights(dim):
    m = random_flow(dim, seed=30 + dim, scale=3.0)
    axes = [np.linspace(-1.0, 2.0, 60 if dim == 2 else 14)] * dim
    X = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
    det = np.linalg.det(m.jacobian(X))
    assert det.min() > 0.0
    # Each layer contributes exp(s) with |s| <= S, so det J is bounded on both sides.
    K, S = len(m._couplings), m._S
    assert det.min() >= np.exp(-K * S) * (1 - 1e-9)
    assert det.max() <= np.exp(K * S) * (1 + 1e-9)
    # The bound is what holds it: the same weights with a loose bound leave that range.
    loose = FlowMapping(
        dim, m._couplings, m._orientation, m._center, m._spread, m._offset, scale_bound=50.0
    )
    det_loose = np.linalg.det(loose.jacobian(X))
    assert det_loose.max() > np.exp(K * S) or det_loose.min() < np.exp(-K * S)


@pytest.mark.parametrize("dim", [2, 3])
def test_backward_is_exact_inverse(dim):
    m = random_flow(dim, seed=40 + dim, scale=2.0)
    X = points(dim, 200, seed=4)
    Q = quat.normalize(np.random.default_rng(4).normal(size=(200, 4)))
    if dim == 2:
        Q = quat.from_yaw(np.linspace(-3, 3, 200))
    X2, Q2 = m.forward(X, Q)
    Xb, Qb = m.backward(X2, Q2)
    np.testing.assert_allclose(Xb, X, rtol=0, atol=1e-10)
    assert quat.angle(Qb, Q).max() < 1e-7


@pytest.mark.parametrize("n", [10_000, 20])  # vectorised and compiled evaluation
@pytest.mark.parametrize("dim", [2, 3])
def test_fast_path_equals_torch_model(dim, n, toy_fit):
    m = toy_fit[2] if dim == 2 else random_flow(3, seed=5)
    X = points(dim, n, seed=6)
    p2, g = m._pose(X)
    with torch.no_grad():
        pt = torch_forward(m, torch.tensor(X)).numpy()
        r = torch_rotvec(m, torch.tensor(X)).numpy()
    np.testing.assert_allclose(p2, pt, rtol=0, atol=1e-9)
    rho = 0.5 * np.pi * (np.concatenate([np.zeros((len(X), 2)), r], 1) if dim == 2 else r)
    np.testing.assert_allclose(g, quat.exp(rho), rtol=0, atol=1e-9)


def test_toy_fit_converges_and_reports(toy_fit):
    local, remote, m = toy_fit
    r = m.fit_report
    assert r.converged
    ep, eq = fit_errors(m, local, remote)
    assert ep.mean() <= 1e-3 and eq.mean() <= 0.025
    assert r.position_error_m == pytest.approx(ep.mean(), rel=1e-9)
    assert r.kernels == TOY_COUPLING_LAYERS
    assert sum(k.startswith("c") and k.endswith("_W0") for k in m._arrays()) == r.kernels


def test_fitted_alpha_minimises_the_jacobian_penalty(toy_fit):
    # Q1's penalty is mean_s ||J(x_s) - alpha I||_F with x_s ~ N(mu_A, 3 Sigma_A) and alpha
    # trained with the networks: at the end of training the reported alpha must be the
    # scale that minimises that mean for the fitted J (here found by a grid search).
    local, _, m = toy_fit
    A = local.positions
    rng = np.random.default_rng(0)
    X = rng.multivariate_normal(A.mean(0), 3.0 * np.cov(A.T, bias=True), 20_000)
    J = m.jacobian(X)
    scales = np.linspace(0.3, 2.0, 341)
    penalty = [np.linalg.norm(J - a * np.eye(2), axis=(1, 2)).mean() for a in scales]
    alpha = m.fit_report.extra["alpha"]
    assert abs(alpha - 1.0) > 0.1  # it moved: a test of alpha, not of its start value
    assert alpha == pytest.approx(scales[np.argmin(penalty)], abs=0.03)


def test_save_load_round_trip(toy_fit, tmp_path):
    local, _, m = toy_fit
    path = m.save(tmp_path / "flow.npz")
    with pytest.raises(FileExistsError):
        m.save(path)
    loaded = load_mapping(path)
    assert isinstance(loaded, FlowMapping)
    assert loaded.fit_report == m.fit_report
    X = points(2, 50, seed=7)
    Q = quat.from_yaw(np.linspace(-1, 1, 50))
    for a, b in zip(loaded.forward(X, Q), m.forward(X, Q), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(loaded.jacobian(X), m.jacobian(X))


def _tamper(src, dst, change):
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    change(arrays)
    with open(dst, "wb") as f:
        np.savez(f, **arrays)
    return dst


@pytest.mark.parametrize(
    "how, match",
    [
        ("wrong_shape", "coupling 1 layer 1"),
        ("missing", "lacks"),
        ("nan", "non-finite"),
        ("bad_spread", "spread"),
        ("other_version", "format version 99"),
        ("truncated", "not a readable"),
    ],
)
def test_tampered_file_fails_cleanly(toy_fit, tmp_path, how, match):
    src = toy_fit[2].save(tmp_path / "ok.npz")

    def change(a):
        if how == "wrong_shape":
            a["a_c1_W1"] = a["a_c1_W1"][:, :-1]
        elif how == "missing":
            del a["a_o_b2"]
        elif how == "nan":
            w = a["a_c0_W0"].copy()
            w[0, 0] = np.nan
            a["a_c0_W0"] = w
        elif how == "bad_spread":
            a["meta"] = np.array(str(a["meta"][()]).replace('"spread": ', '"spread": -'))
        elif how == "other_version":
            meta = str(a["meta"][()])
            assert '"version": 1,' in meta
            a["meta"] = np.array(meta.replace('"version": 1,', '"version": 99,'))

    bad = _tamper(src, tmp_path / f"{how}.npz", change)
    if how == "truncated":
        data = src.read_bytes()
        bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(MappingFileError, match=match):
        load_mapping(bad)


def _fit_stopped_at(step_limit, seed, **kw):
    local, remote, _ = toy_poses(1)
    seen = []

    def stop(step, pos_err, ori_err):
        seen.append((pos_err, ori_err))
        if step >= step_limit:
            raise KeyboardInterrupt

    with pytest.warns(RuntimeWarning, match="interrupted"):
        m = FlowMapping.fit(local, remote, seed=seed, callback=stop, **kw)
    return m, seen


def test_keyboard_interrupt_keeps_best_model_not_converged(capsys):
    m, seen = _fit_stopped_at(40, seed=0, progress=True)
    # The progress bar showed the current errors.
    assert "pos_mm=" in capsys.readouterr().err
    r = m.fit_report
    assert not r.converged
    assert r.iterations == 40
    # The returned model is the best seen, far better than the identity it started from.
    assert r.position_error_m <= min(p for p, _ in seen) * (1 + 1e-9)
    assert r.position_error_m < 0.5 * seen[0][0]


def test_same_seed_same_mapping_other_seed_differs():
    a, _ = _fit_stopped_at(25, seed=3, progress=False)
    b, _ = _fit_stopped_at(25, seed=3, progress=False)
    c, _ = _fit_stopped_at(25, seed=4, progress=False)
    for k, v in a._arrays().items():
        np.testing.assert_array_equal(v, b._arrays()[k])
    assert np.abs(a._arrays()["c0_W0"] - c._arrays()["c0_W0"]).max() > 1e-3


def test_step_budget_stops_deterministically_with_warning():
    local, remote, _ = toy_poses(10)
    kw = {"max_steps": 60, "progress": False, "seed": 2}
    with pytest.warns(RuntimeWarning, match="max_steps=60"):
        a = FlowMapping.fit(local, remote, **kw)
    r = a.fit_report
    assert not r.converged and r.position_error_m > 1e-3
    assert r.iterations == 60 == r.extra["adam_steps"] + r.extra["lm_iterations"]
    with pytest.warns(RuntimeWarning, match="max_steps=60"):
        b = FlowMapping.fit(local, remote, **kw)
    assert b.fit_report.iterations == 60
    for k, v in a._arrays().items():
        np.testing.assert_array_equal(v, b._arrays()[k])


@pytest.mark.slow
def test_step_budget_counts_polish_iterations():
    # With a negligible learning rate Adam plateaus at once, so the learning rate decays
    # and the Levenberg-Marquardt polish runs well within the budget (it alone reaches the
    # position tolerance; the orientation never does, so the budget ends the fit). Its
    # iterations count against the budget: Adam gets only what is left.
    local, remote, _ = toy_poses(1)
    budget = 500
    with pytest.warns(RuntimeWarning, match=f"max_steps={budget}"):
        m = FlowMapping.fit(local, remote, max_steps=budget, learning_rate=1e-9, progress=False)
    r = m.fit_report
    assert r.extra["lm_polishes"] >= 1, "the budget did not reach the polish"
    assert r.extra["lm_iterations"] >= 1
    assert r.iterations == budget == r.extra["adam_steps"] + r.extra["lm_iterations"]
    # Adam at that rate leaves the position error at the identity's; the polish fixed it.
    ep, _ = fit_errors(m, local, remote)
    assert ep.mean() <= 1e-3 and not r.converged


def test_the_polish_follows_the_plateaus_and_lowers_the_error_adam_left(monkeypatch):
    # The test above in a few dozen steps: a short patience brings the plateaus (and the
    # polish) early, and one outer Levenberg-Marquardt iteration is enough to see it work.
    monkeypatch.setattr(_train, "_PATIENCE", 10)
    monkeypatch.setattr(_train, "_LM_ITERS", 1)
    local, remote, _ = toy_poses(1)
    kw = dict(max_steps=40, learning_rate=1e-9, progress=False)
    with pytest.warns(RuntimeWarning, match="max_steps=40"):
        adam = FlowMapping.fit(local, remote, polish=False, **kw)
    with pytest.warns(RuntimeWarning, match="max_steps=40"):
        polished = FlowMapping.fit(local, remote, **kw)
    r = polished.fit_report
    assert r.extra["lm_polishes"] == 1 and r.extra["lm_iterations"] == 1
    assert r.iterations == 40 == r.extra["adam_steps"] + r.extra["lm_iterations"]
    assert adam.fit_report.extra["lm_polishes"] == 0
    assert r.position_error_m < 0.95 * adam.fit_report.position_error_m


def test_fit_trains_on_one_thread_and_restores_the_count():
    original = torch.get_num_threads()
    seen = []
    local, remote, _ = toy_poses(1)
    try:
        torch.set_num_threads(2)
        with pytest.warns(RuntimeWarning, match="max_steps"):
            FlowMapping.fit(
                local,
                remote,
                max_steps=3,
                progress=False,
                callback=lambda *_: seen.append(torch.get_num_threads()),
            )
        assert len(seen) >= 3 and set(seen) == {1} and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(original)


def test_time_budget_returns_unconverged_with_warning():
    local, remote, _ = toy_poses(10)
    with pytest.warns(RuntimeWarning, match="max_seconds"):
        m = FlowMapping.fit(local, remote, max_seconds=0.5, progress=False)
    assert not m.fit_report.converged
    assert m.fit_report.position_error_m > 1e-3


#: One step of the fit, generously: an Adam step of the toy N_s = 10 fit took ~5 ms and a
#: Levenberg-Marquardt iteration (a step too) ~0.45 s on the busy 2-core development
#: machine; the budget is to hold within 10 % plus one step.
ONE_STEP_S = 0.6


@pytest.mark.parametrize("budget", [1e-9, 0.05, 0.3])
def test_the_time_budget_covers_the_whole_call(budget):
    local, remote, _ = toy_poses(10)
    t0 = time.perf_counter()
    with pytest.warns(RuntimeWarning, match=f"max_seconds={budget:g}"):
        m = FlowMapping.fit(local, remote, max_seconds=budget, progress=False)
    elapsed = time.perf_counter() - t0
    assert elapsed <= 1.1 * budget + ONE_STEP_S
    assert not m.fit_report.converged
    # A mapping all the same: the start (the identity flow) or the best found so far.
    p, _ = m.forward(local.positions, local.quaternions)
    assert np.isfinite(p).all() and m.fit_report.train_time_s <= elapsed


_FRESH_FIT = """
import json, sys, time, warnings
from drake_teleop.mappings import FlowMapping
from drake_teleop.tasks.toy2d.scene import toy_poses
local, remote, _ = toy_poses(10)
out = []
for budget in map(float, sys.argv[1:]):
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = FlowMapping.fit(local, remote, max_seconds=budget, progress=False)
    out.append([budget, time.perf_counter() - t0, m.fit_report.iterations, "torch" in sys.modules])
print(json.dumps(out))
"""


@pytest.mark.slow
def test_a_first_fit_in_a_process_keeps_its_budget_through_the_imports():
    """A process's first fit imports torch (~1.4 s), its optimiser (~2.4 s) and loads the
    evaluation kernels: all of it within the budget (1e-9 s took 2.7 s, 10 s took 12.7 s)."""
    budgets = ["1e-9", "0.5", "1e-9", "8"]
    proc = subprocess.run(
        [sys.executable, "-c", _FRESH_FIT, *budgets],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert proc.returncode == 0, proc.stderr
    runs = json.loads(proc.stdout)
    for budget, elapsed, _, _ in runs:
        assert elapsed <= 1.1 * budget + ONE_STEP_S, (budget, elapsed)
    # A spent budget trains nothing; 8 s leaves time to train after the imports.
    assert runs[0][2] == 0
    assert runs[-1][2] > 0 and runs[-1][3]


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"lambdas": (0.1, 0.2)}, "lambdas"),
        ({"lambdas": (0.1, -1.0, 0.3)}, "lambdas"),
        ({"coupling_layers": 0}, "coupling_layers"),
        ({"hidden_units": 2.5}, "hidden_units"),
        ({"max_seconds": float("nan")}, "max_seconds"),
        ({"max_steps": 0}, "max_steps"),
        ({"max_steps": 10.0}, "max_steps"),
        ({"position_tolerance": 0.0}, "position_tolerance"),
    ],
)
def test_bad_arguments_raise_before_training(kw, match):
    local, remote, _ = toy_poses(1)
    with pytest.raises(MappingInputError, match=match):
        FlowMapping.fit(local, remote, progress=False, **kw)


def test_planar_outputs_stay_planar(toy_fit):
    m = toy_fit[2]
    X = points(2, 100, seed=8)
    _, q2 = m.forward(X, quat.from_yaw(np.zeros(100)))
    assert np.abs(q2[:, 1:3]).max() == 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, w2 = m.forward_velocity(X, q2, np.ones((100, 2)), np.zeros((100, 3)))
    assert np.abs(w2[:, :2]).max() == 0.0


@pytest.mark.parametrize("dim", [2, 3])
def test_compiled_and_vectorised_paths_agree(dim):
    """Small batches run compiled per-point loops, large ones NumPy array ops."""
    m = random_flow(dim, seed=50 + dim, scale=1.5)
    rng = np.random.default_rng(9)
    X = points(dim, 150, seed=9)
    Q = (
        quat.normalize(rng.normal(size=(150, 4)))
        if dim == 3
        else quat.from_yaw(rng.normal(size=150))
    )
    v = rng.normal(size=(150, dim))
    w = np.zeros((150, 3))
    w[:, 2] = 1.0

    def everything():
        X2, Q2 = m.forward(X, Q)
        return [
            X2,
            Q2,
            *m.backward(X2, Q2),
            m.jacobian(X),
            *m._derivatives(X)[2:],
            *m.forward_velocity(X, Q, v, w),
            *m.backward_velocity(X2, Q2, v, w),
        ]

    m.compiled_batch_limit = 10**9
    compiled = everything()
    m.compiled_batch_limit = 0
    vectorised = everything()
    # Same maths in another summation order; the strongly non-linear random weights amplify
    # rounding in the inverse to ~1e-11.
    for a, b in zip(compiled, vectorised, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)
