"""One contract suite for every mapping kind.

Each kind is one entry of ``KINDS``: how to fit it on ``(local, remote)`` and what it
promises. Adding a kind is one line, e.g.
``"other": Kind(lambda l, r: OtherMapping.fit(l, r, max_steps=200), identity_tol=1e-4)``.
Fits are cached per (kind, scene), so each scene is fitted once per kind.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from drake_teleop.mappings import (
    DirectMapping,
    FlowMapping,
    IterativeMapping,
    Mapping,
    Poses,
    load_mapping,
)
from drake_teleop.mappings import quaternion as quat
from drake_teleop.tasks.toy2d.scene import toy_poses


@dataclass(frozen=True)
class Kind:
    """What a mapping kind promises.

    Attributes:
        fit: ``(local, remote) -> Mapping`` (bake any training budget in here).
        meets_tolerance: mean errors at the fitted points are within the paper's
            tolerances (1 mm, 0.025 rad).
        round_trip_tol: ``backward(forward(x))`` error bound, metres and radians.
        identity_tol: fitted on identical workspaces, how far from the identity it may be.
        fd_rtol: relative tolerance against central finite differences.
    """

    fit: Callable[[Poses, Poses], Mapping]
    meets_tolerance: bool = True
    round_trip_tol: float = 1e-9
    identity_tol: float = 1e-9
    fd_rtol: float = 1e-6


KINDS = {
    "iterative": Kind(IterativeMapping.fit),
    "direct": Kind(DirectMapping.fit, meets_tolerance=False),
    # A step budget, so that pass/fail does not depend on the machine's load: the scenes
    # below converge in 350-2,460 steps (toy-10 and 2d-b the most, 1.5-12 s on one core);
    # max_seconds is only a safety net against a hang.
    "flow": Kind(
        lambda l, r: FlowMapping.fit(l, r, max_steps=5000, max_seconds=600, progress=False)
    ),
}

POSITION_TOLERANCE = 1e-3
ORIENTATION_TOLERANCE = 0.025


def random_scene(dim: int, n: int, seed: int) -> tuple[Poses, Poses]:
    """``n`` objects in the unit box, moved by up to ~10 cm and turned by up to ~70 deg."""
    rng = np.random.default_rng(seed)
    lp = rng.uniform(0.0, 1.0, (n, dim))
    rp = lp + rng.normal(scale=0.05, size=(n, dim))
    if dim == 2:
        lq = quat.from_yaw(rng.uniform(-np.pi, np.pi, n))
        offset = quat.from_yaw(rng.uniform(-1.2, 1.2, n))
    else:
        lq = quat.normalize(rng.normal(size=(n, 4)))
        offset = quat.from_axis_angle(rng.normal(size=(n, 3)), rng.uniform(-1.2, 1.2, n))
    return Poses(lp, lq), Poses(rp, quat.multiply(offset, lq))


def toy_scene(ns: int) -> tuple[Poses, Poses]:
    local, remote, _ = toy_poses(ns)
    return local, remote


SCENES = {
    "toy-1": lambda: toy_scene(1),
    "toy-10": lambda: toy_scene(10),
    "2d-a": lambda: random_scene(2, 6, 11),
    "2d-b": lambda: random_scene(2, 12, 12),
    "3d-a": lambda: random_scene(3, 6, 21),
    "3d-b": lambda: random_scene(3, 10, 22),
}

_FITS: dict[tuple[str, str], tuple[Poses, Poses, Mapping]] = {}


def fitted(kind: str, scene: str) -> tuple[Poses, Poses, Mapping]:
    key = (kind, scene)
    if key not in _FITS:
        local, remote = SCENES[scene]()
        _FITS[key] = (local, remote, KINDS[kind].fit(local, remote))
    return _FITS[key]


def grid(local: Poses, per_axis: int) -> np.ndarray:
    """A grid over the local points' bounding box plus a margin of 30 % (at least 0.2 m)."""
    lo, hi = local.positions.min(0), local.positions.max(0)
    margin = np.maximum(0.3 * (hi - lo), 0.2)
    axes = [np.linspace(a - m, b + m, per_axis) for a, b, m in zip(lo, hi, margin, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, local.dim)


def random_orientations(dim: int, n: int, rng) -> np.ndarray:
    if dim == 2:
        return quat.from_yaw(rng.uniform(-np.pi, np.pi, n))
    return quat.normalize(rng.normal(size=(n, 4)))


def random_angular_velocity(dim: int, n: int, rng) -> np.ndarray:
    w = rng.normal(size=(n, 3))
    if dim == 2:
        w[:, :2] = 0.0
    return w


def sample(local: Poses, n: int, seed: int):
    """Positions near and between the fitted points (where the kernels act)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(local), n)
    p = local.positions[idx] + rng.normal(scale=0.05, size=(n, local.dim))
    return p, random_orientations(local.dim, n, rng), rng


def angular_velocity_fd(f, p, q, v, w, h):
    """World-frame angular velocity of the mapped orientation along ``p + t v``,
    ``q(t) = exp(t w / 2) q``, by differencing: ``w' = 2 vec(dq'/dt conj(q'))``."""
    dq = quat.exp(0.5 * h * w)
    p_plus, q_plus = f(p + h * v, quat.multiply(dq, q))
    p_minus, q_minus = f(p - h * v, quat.multiply(quat.conjugate(dq), q))
    _, q0 = f(p, q)
    # q and -q are the same rotation: difference the representatives on q0's side.
    q_plus = np.where(np.sum(q_plus * q0, -1, keepdims=True) < 0, -q_plus, q_plus)
    q_minus = np.where(np.sum(q_minus * q0, -1, keepdims=True) < 0, -q_minus, q_minus)
    dqdt = (q_plus - q_minus) / (2 * h)
    return (p_plus - p_minus) / (2 * h), 2.0 * quat.multiply(dqdt, quat.conjugate(q0))[:, 1:]


def rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Full rotation angle between unit quaternions, written here independently of the
    toolkit: with ``b`` on ``a``'s side (``a . b >= 0``) the angle between them as 4-vectors
    is ``2 atan2(|a - b|, |a + b|)``, and a rotation angle is twice that."""
    b = np.where(np.sum(a * b, -1, keepdims=True) < 0, -b, b)
    return 4.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def fit_errors(m: Mapping, local: Poses, remote: Poses) -> tuple[np.ndarray, np.ndarray]:
    """Per-point position (m) and rotation angle (rad) errors of ``m`` at the fitted points,
    from ``forward`` alone (not from the library's error function the fit report uses)."""
    p2, q2 = m.forward(local.positions, local.quaternions)
    ep = np.sqrt(np.sum((p2 - remote.positions) ** 2, axis=1))
    return ep, rotation_angle(q2, remote.quaternions)


def assert_close_fd(analytic, numeric, rtol, what):
    scale = 1.0 + np.abs(numeric).max()
    err = np.abs(analytic - numeric).max()
    assert err <= rtol * scale, f"{what}: max deviation {err:.3g} from finite differences"


#: Fits of several seconds on one core; the fast tier keeps the flow on 2d-a and 3d-a.
SLOW_FITS = {("flow", "toy-1"), ("flow", "toy-10"), ("flow", "2d-b"), ("flow", "3d-b")}


def _pair(kind: str, scene: str):
    return pytest.param(kind, scene, marks=[pytest.mark.slow] if (kind, scene) in SLOW_FITS else [])


PAIRS = [_pair(k, s) for k in KINDS for s in SCENES]
IDS = [f"{k}-{s}" for k in KINDS for s in SCENES]


@pytest.mark.parametrize("kind, scene", PAIRS, ids=IDS)
def test_tolerance_met_at_fitted_points(kind, scene):
    local, remote, m = fitted(kind, scene)
    ep, eq = fit_errors(m, local, remote)
    report = m.fit_report
    assert report is not None
    # The report tells the truth about the mapping it is attached to.
    assert report.position_error_m == pytest.approx(ep.mean(), rel=1e-9, abs=1e-12)
    assert report.orientation_error_rad == pytest.approx(eq.mean(), rel=1e-7, abs=1e-9)
    assert report.max_position_error_m == pytest.approx(ep.max(), rel=1e-9, abs=1e-12)
    assert report.max_orientation_error_rad == pytest.approx(eq.max(), rel=1e-7, abs=1e-9)
    if KINDS[kind].meets_tolerance:
        assert report.converged
        assert ep.mean() <= POSITION_TOLERANCE
        assert eq.mean() <= ORIENTATION_TOLERANCE


@pytest.mark.parametrize("kind, scene", PAIRS, ids=IDS)
def test_jacobian_determinant_positive_on_workspace_grid(kind, scene):
    local, _, m = fitted(kind, scene)
    X = grid(local, 40 if local.dim == 2 else 12)
    det = np.linalg.det(m.jacobian(X))
    assert det.min() > 0.0, f"det J = {det.min():.3g} at {X[np.argmin(det)]}"


@pytest.mark.parametrize("kind, scene", PAIRS, ids=IDS)
def test_round_trip(kind, scene):
    local, remote, m = fitted(kind, scene)
    tol = KINDS[kind].round_trip_tol
    rng = np.random.default_rng(5)
    X = np.vstack([grid(local, 15 if local.dim == 2 else 6), local.positions])
    Q = random_orientations(local.dim, len(X), rng)
    X2, Q2 = m.forward(X, Q)
    Xb, Qb = m.backward(X2, Q2)
    assert np.abs(Xb - X).max() <= tol
    assert quat.angle(Qb, Q).max() <= tol
    # And the other way round, starting on the remote side.
    Y = np.vstack([grid(remote, 15 if local.dim == 2 else 6), remote.positions])
    R = random_orientations(local.dim, len(Y), rng)
    Yf, Rf = m.forward(*m.backward(Y, R))
    assert np.abs(Yf - Y).max() <= tol
    assert quat.angle(Rf, R).max() <= tol


@pytest.mark.parametrize("kind, scene", PAIRS, ids=IDS)
def test_jacobian_matches_finite_differences(kind, scene):
    local, _, m = fitted(kind, scene)
    p, q, _ = sample(local, 40, seed=1)
    h = 1e-6
    cols = [
        (m.forward(p + h * e, q)[0] - m.forward(p - h * e, q)[0]) / (2 * h)
        for e in np.eye(local.dim)
    ]
    assert_close_fd(m.jacobian(p), np.stack(cols, -1), KINDS[kind].fd_rtol, "J")


@pytest.mark.parametrize("kind, scene", PAIRS, ids=IDS)
def test_forward_velocity_matches_finite_differences(kind, scene):
    local, _, m = fitted(kind, scene)
    p, q, rng = sample(local, 40, seed=2)
    v = rng.normal(size=p.shape)
    w = random_angular_velocity(local.dim, len(p), rng)
    v2, w2 = m.forward_velocity(p, q, v, w)
    v_fd, w_fd = angular_velocity_fd(m.forward, p, q, v, w, 1e-6)
    assert_close_fd(v2, v_fd, KINDS[kind].fd_rtol, "forward linear velocity")
    assert_close_fd(w2, w_fd, KINDS[kind].fd_rtol, "forward angular velocity")
    if local.dim == 2:
        np.testing.assert_array_equal(w2[:, :2], 0.0)


@pytest.mark.parametrize("kind, scene", PAIRS, ids=IDS)
def test_backward_velocity_matches_finite_differences(kind, scene):
    local, _, m = fitted(kind, scene)
    p, q, rng = sample(local, 40, seed=3)
    p2, q2 = m.forward(p, q)
    v2 = rng.normal(size=p.shape)
    w2 = random_angular_velocity(local.dim, len(p), rng)
    v, w = m.backward_velocity(p2, q2, v2, w2)
    v_fd, w_fd = angular_velocity_fd(m.backward, p2, q2, v2, w2, 1e-6)
    assert_close_fd(v, v_fd, KINDS[kind].fd_rtol, "backward linear velocity")
    assert_close_fd(w, w_fd, KINDS[kind].fd_rtol, "backward angular velocity")
    if local.dim == 2:
        np.testing.assert_array_equal(w[:, :2], 0.0)


@pytest.mark.parametrize("kind, scene", PAIRS, ids=IDS)
@pytest.mark.parametrize("n", [1, 40, 100])  # 100: past the flow's compiled-batch limit
def test_pose_and_velocity_in_one_call_equal_the_two_calls(kind, scene, n):
    local, _, m = fitted(kind, scene)
    p, q, rng = sample(local, n, seed=7)
    v = rng.normal(size=p.shape)
    w = random_angular_velocity(local.dim, len(p), rng)
    if n == 1:  # one pose as plain vectors: the single-point form
        p, q, v, w = p[0], q[0], v[0], w[0]
    fused = m.forward_with_velocity(p, q, v, w)
    apart = (*m.forward(p, q), *m.forward_velocity(p, q, v, w))
    for a, b, name in zip(fused, apart, ("p2", "q2", "v2", "w2"), strict=True):
        assert a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=f"forward {name}")
    p2, q2 = apart[0], apart[1]
    fused = m.backward_with_velocity(p2, q2, v, w)
    apart = (*m.backward(p2, q2), *m.backward_velocity(p2, q2, v, w))
    for a, b, name in zip(fused, apart, ("p", "q", "v", "w"), strict=True):
        assert a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=f"backward {name}")


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("scene", ["toy-10", "3d-a"])
def test_identical_workspaces_give_identity(kind, scene):
    local, _ = SCENES[scene]()
    m = KINDS[kind].fit(local, local)
    tol = KINDS[kind].identity_tol
    rng = np.random.default_rng(7)
    X = grid(local, 10 if local.dim == 2 else 5)
    Q = random_orientations(local.dim, len(X), rng)
    X2, Q2 = m.forward(X, Q)
    assert np.abs(X2 - X).max() <= tol
    assert quat.angle(Q2, Q).max() <= tol
    J = m.jacobian(X)
    assert np.abs(J - np.eye(local.dim)).max() <= tol
    v = rng.normal(size=X.shape)
    w = random_angular_velocity(local.dim, len(X), rng)
    v2, w2 = m.forward_velocity(X, Q, v, w)
    assert np.abs(v2 - v).max() <= tol * (1 + np.abs(v).max())
    assert np.abs(w2 - w).max() <= tol * (1 + np.abs(v).max() + np.abs(w).max())


@pytest.mark.parametrize(
    "kind, scene",
    [_pair(k, s) for s in ["toy-1", "3d-a"] for k in KINDS],
    ids=[f"{s}-{k}" for s in ["toy-1", "3d-a"] for k in KINDS],
)
def test_save_load_round_trip(kind, scene, tmp_path):
    local, remote, m = fitted(kind, scene)
    path = m.save(tmp_path / f"{kind}.npz")
    loaded = load_mapping(path)
    assert type(loaded) is type(m) and loaded.dim == m.dim
    assert loaded.fit_report == m.fit_report
    p, q, rng = sample(local, 20, seed=4)
    v = rng.normal(size=p.shape)
    w = random_angular_velocity(local.dim, len(p), rng)
    for a, b in [
        (loaded.forward(p, q), m.forward(p, q)),
        (loaded.backward(p, q), m.backward(p, q)),
        ((loaded.jacobian(p),), (m.jacobian(p),)),
        (loaded.forward_velocity(p, q, v, w), m.forward_velocity(p, q, v, w)),
        (loaded.backward_velocity(p, q, v, w), m.backward_velocity(p, q, v, w)),
    ]:
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind, scene", PAIRS, ids=IDS)
def test_derivatives_primitive_agrees_with_public_methods(kind, scene):
    # W (the map from dx/dt to the angular velocity of g) is only reachable through this
    # primitive; the base class' velocity fallbacks are built on it.
    local, _, m = fitted(kind, scene)
    p, q, rng = sample(local, 30, seed=6)
    v = rng.normal(size=p.shape)
    w = random_angular_velocity(local.dim, len(p), rng)
    p2, g, J, W = m._derivatives(p)
    assert J.shape == (len(p), local.dim, local.dim) and W.shape == (len(p), 3, local.dim)
    f2, q2 = m.forward(p, q)
    np.testing.assert_allclose(p2, f2, rtol=0, atol=1e-12)
    assert quat.angle(quat.multiply(g, q), q2).max() <= 1e-9
    v2, w2 = m.forward_velocity(p, q, v, w)
    np.testing.assert_allclose(np.einsum("mij,mj->mi", J, v), v2, rtol=0, atol=1e-10)
    np.testing.assert_allclose(
        quat.rotate(g, w) + np.einsum("mij,mj->mi", W, v), w2, rtol=0, atol=1e-10
    )
    # The base class' fallbacks (used by kinds that do not fuse) agree too.
    vb, wb = Mapping._backward_velocity(m, f2, v2, w2)
    np.testing.assert_allclose(vb, v, rtol=0, atol=1e-8)
    np.testing.assert_allclose(wb, w, rtol=0, atol=1e-8)
