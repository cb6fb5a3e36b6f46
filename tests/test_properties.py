"""Property tests of the mapping contract on random scenes (Hypothesis).

A scene is a few rigid objects with random local and remote poses; each carries ``N_s``
points (its centre, or points within 3 cm of it) rigidly, as in the paper's toy scene. For
every fitted mapping the contract of ``drake_teleop.mappings.base`` must hold at random
points around the objects, whether or not the fit met its tolerances:

* ``backward(forward(x, q)) == (x, q)``;
* ``det J > 0``;
* ``J`` equals central finite differences of ``forward``;
* ``forward_velocity``'s linear part is ``J v``, and ``backward_velocity`` undoes it.

Scenes whose objects stand closer than ``MIN_SPACING_M`` on either side are discarded
(``assume``): there the paper's method cannot separate the objects' motions; so are scenes
with two points of one object closer than ``MIN_POINT_GAP_M`` but not equal (the iterative
fit refuses points closer than 1 um). The runs are derandomised and small, so CI time is
bounded; ``pytest tests/test_properties.py --hypothesis-show-statistics`` prints how many
draws each test discarded.

Hypothesis also draws numbers it finds in the source of the package's imported modules, so
the examples would depend on which modules earlier tests happened to import; importing
every module of the package first makes them the same in a full run and a single-file run.
"""

from __future__ import annotations

import importlib
import pkgutil
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from test_contract import fit_errors

import drake_teleop
from drake_teleop.mappings import (
    DirectMapping,
    FlowMapping,
    IterativeMapping,
    Poses,
)
from drake_teleop.mappings import quaternion as quat

for _module in pkgutil.walk_packages(drake_teleop.__path__, "drake_teleop."):
    if not _module.name.endswith("__main__"):  # importing one would run it
        importlib.import_module(_module.name)

#: Closest two object centres may stand on either side.
MIN_SPACING_M = 0.15
#: Farthest a point of an object lies from its centre, per coordinate.
OBJECT_HALF_SIZE_M = 0.03
#: Closest two points of one object may be, unless they coincide.
MIN_POINT_GAP_M = 0.005

SETTINGS = {
    "deadline": None,
    "derandomize": True,
    "database": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.filter_too_much],
}


def _floats(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def _directions(draw, n):
    """``n`` unit 3-vectors from azimuth and height (no draw is rejected)."""
    azimuth = draw(arrays(np.float64, n, elements=_floats(-np.pi, np.pi)))
    z = draw(arrays(np.float64, n, elements=_floats(-1.0, 1.0)))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(azimuth), r * np.sin(azimuth), z], -1)


@st.composite
def _rotations(draw, n, max_angle=np.pi):
    """``n`` unit quaternions: an axis and an angle in ``[-max_angle, max_angle]``."""
    angles = draw(arrays(np.float64, n, elements=_floats(-max_angle, max_angle)))
    return quat.from_axis_angle(draw(_directions(n)), angles)


def _rotate(q, offsets, dim):
    R = quat.to_matrix(q)[:dim, :dim]
    return offsets @ R.T


@st.composite
def scenes(draw, dim):
    """``(local, remote)`` poses of 2-4 objects with 1-3 points each."""
    n_objects = draw(st.integers(2, 4))
    n_s = draw(st.integers(1, 3))
    centres = draw(arrays(np.float64, (n_objects, dim), elements=_floats(0.0, 1.0)))
    moves = draw(arrays(np.float64, (n_objects, dim), elements=_floats(-0.1, 0.1)))
    if dim == 2:
        q_local = quat.from_yaw(draw(arrays(np.float64, n_objects, elements=_floats(-3.1, 3.1))))
        turns = quat.from_yaw(draw(arrays(np.float64, n_objects, elements=_floats(-1.2, 1.2))))
    else:
        q_local = draw(_rotations(n_objects))
        turns = draw(_rotations(n_objects, max_angle=1.2))
    q_remote = quat.multiply(turns, q_local)
    if n_s == 1:
        offsets = np.zeros((1, dim))
    else:
        h = OBJECT_HALF_SIZE_M
        offsets = draw(arrays(np.float64, (n_s, dim), elements=_floats(-h, h)))
        equal = np.all(offsets[:, None] == offsets[None], axis=-1)  # not a norm: it underflows
        gaps = np.linalg.norm(offsets[:, None] - offsets[None], axis=-1)
        assume(np.all(equal | (gaps >= MIN_POINT_GAP_M)))
    remote_centres = centres + moves
    for c in (centres, remote_centres):
        gaps = np.linalg.norm(c[:, None] - c[None], axis=-1)[np.triu_indices(n_objects, 1)]
        assume(gaps.min() >= MIN_SPACING_M)
    lp, rp, lq, rq = [], [], [], []
    for k in range(n_objects):
        lp.append(centres[k] + _rotate(q_local[k], offsets, dim))
        rp.append(remote_centres[k] + _rotate(q_remote[k], offsets, dim))
        lq.append(np.tile(q_local[k], (n_s, 1)))
        rq.append(np.tile(q_remote[k], (n_s, 1)))
    return Poses(np.vstack(lp), np.vstack(lq)), Poses(np.vstack(rp), np.vstack(rq))


def _queries(local: Poses, seed: int, n: int = 12):
    """Random poses and twists near the objects (where the kernels act) and a bit beyond."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(local), n)
    p = local.positions[idx] + rng.normal(scale=0.08, size=(n, local.dim))
    if local.dim == 2:
        q = quat.from_yaw(rng.uniform(-np.pi, np.pi, n))
        w = np.zeros((n, 3))
        w[:, 2] = rng.normal(size=n)
    else:
        q = quat.normalize(rng.normal(size=(n, 4)))
        w = rng.normal(size=(n, 3))
    return p, q, rng.normal(size=(n, local.dim)), w


def check_contract(m, local: Poses, seed: int, *, round_trip_tol=1e-9, fd_rtol=1e-6):
    """Assert the mapping contract at random points around ``local``."""
    p, q, v, w = _queries(local, seed)
    p = np.vstack([p, local.positions])
    q = np.vstack([q, local.quaternions])
    v = np.vstack([v, np.ones_like(local.positions)])
    w = np.vstack([w, np.tile([0.0, 0.0, 1.0], (len(local), 1))])
    # Round trip of poses.
    p2, q2 = m.forward(p, q)
    pb, qb = m.backward(p2, q2)
    assert np.abs(pb - p).max() <= round_trip_tol
    assert quat.angle(qb, q).max() <= round_trip_tol
    # det J > 0.
    J = m.jacobian(p)
    det = np.linalg.det(J)
    assert det.min() > 0.0, f"det J = {det.min():.3g} at {p[np.argmin(det)]}"
    # J against central finite differences of forward.
    h = 1e-6
    fd = np.stack(
        [
            (m.forward(p + h * e, q)[0] - m.forward(p - h * e, q)[0]) / (2 * h)
            for e in np.eye(m.dim)
        ],
        -1,
    )
    err = np.abs(J - fd).max()
    assert err <= fd_rtol * (1.0 + np.abs(fd).max()), f"J deviates {err:.3g} from differences"
    # Velocities: linear part is J v; backward undoes forward.
    v2, w2 = m.forward_velocity(p, q, v, w)
    np.testing.assert_allclose(v2, np.einsum("mij,mj->mi", J, v), rtol=0, atol=1e-10)
    vb, wb = m.backward_velocity(p2, q2, v2, w2)
    scale = 1.0 + np.abs(v).max() + np.abs(w).max()
    assert np.abs(vb - v).max() <= 1e-8 * scale
    assert np.abs(wb - w).max() <= 1e-8 * scale
    if m.dim == 2:
        assert np.abs(w2[:, :2]).max() == 0.0 and np.abs(wb[:, :2]).max() == 0.0


# ----------------------------------------------------------------------------- iterative


@pytest.mark.parametrize("dim", [2, 3])
@settings(max_examples=100, **SETTINGS)
@given(data=st.data())
@pytest.mark.slow
def test_iterative_mapping_contract_on_random_scenes(dim, data):
    local, remote = data.draw(scenes(dim), label="scene")
    seed = data.draw(st.integers(0, 2**31 - 1), label="query seed")
    m = IterativeMapping.fit(local, remote)
    # Objects this far apart, moved by up to 10 cm and turned by up to 69 deg, are within
    # reach of the method: it must meet the paper's tolerances.
    ep, eq = fit_errors(m, local, remote)
    assert ep.mean() <= 1e-3 and eq.mean() <= 0.025
    check_contract(m, local, seed)


# ----------------------------------------------------------------------------- direct


@pytest.mark.parametrize("dim", [2, 3])
@settings(max_examples=25, **SETTINGS)
@given(data=st.data())
def test_direct_mapping_contract_on_random_scenes(dim, data):
    local, remote = data.draw(scenes(dim), label="scene")
    seed = data.draw(st.integers(0, 2**31 - 1), label="query seed")
    m = DirectMapping.fit(local, remote)
    check_contract(m, local, seed)
    # A rigid transform: J is the same rotation everywhere.
    J = m.jacobian(_queries(local, seed)[0])
    np.testing.assert_allclose(
        J @ np.swapaxes(J, 1, 2), np.broadcast_to(np.eye(dim), J.shape), atol=1e-12
    )
    np.testing.assert_allclose(J, np.broadcast_to(J[0], J.shape), atol=1e-15)


@pytest.mark.parametrize("dim", [2, 3])
@settings(max_examples=25, **SETTINGS)
@given(data=st.data())
def test_direct_fit_recovers_an_exact_rigid_transform(dim, data):
    # The analytic answer: remote = R local + t exactly, orientations turned by R.
    local, _ = data.draw(scenes(dim), label="scene")
    if dim == 2:
        q_R = quat.from_yaw(data.draw(_floats(-3.1, 3.1), label="yaw"))
    else:
        q_R = data.draw(_rotations(1), label="rotation")[0]
    t = data.draw(arrays(np.float64, dim, elements=_floats(-1.0, 1.0)), label="t")
    R = quat.to_matrix(q_R)[:dim, :dim]
    remote = Poses(
        local.positions @ R.T + t,
        quat.multiply(np.broadcast_to(q_R, local.quaternions.shape), local.quaternions),
    )
    # Kabsch pins down R (a proper rotation) once the centred points span a line in 2D, a
    # plane in 3D.
    centred = local.positions - local.positions.mean(0)
    assume(np.linalg.svd(centred, compute_uv=False)[dim - 2] > 1e-2)
    m = DirectMapping.fit(local, remote)
    np.testing.assert_allclose(m.R, R, atol=1e-9)
    np.testing.assert_allclose(m.t, t, atol=1e-9)
    ep, eq = fit_errors(m, local, remote)
    assert ep.max() <= 1e-9 and eq.max() <= 1e-7


# ------------------------------------------------------------ samples as they come


@st.composite
def _with_repeats(draw, dim):
    """A scene, and the same scene with copies of some of its pose pairs appended, each
    moved by less than a micrometre on either side (a repeat up to rounding, or a sample
    taken twice by perception). Returns ``(base, with_copies, picks)``."""
    local, remote = draw(scenes(dim))
    n = len(local)
    picks = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=4))
    k = len(picks)
    tiny = st.one_of(st.just(0.0), _floats(-3e-7, 3e-7), _floats(-1e-15, 1e-15))
    moves = [draw(arrays(np.float64, (k, dim), elements=tiny)) for _ in range(2)]
    copies = tuple(
        Poses(
            np.vstack([p.positions, p.positions[picks] + d]),
            np.vstack([p.quaternions, p.quaternions[picks]]),
        )
        for p, d in ((local, moves[0]), (remote, moves[1]))
    )
    # The scene as the copies' first rows: Poses normalises its quaternions, which may move
    # their last bits.
    base = tuple(c.take(np.arange(n)) for c in copies)
    return base, copies, picks


@pytest.mark.parametrize("fit", ["direct", pytest.param("iterative", marks=pytest.mark.slow)])
@pytest.mark.parametrize("dim", [2, 3])
@settings(max_examples=20, **SETTINGS)
@given(data=st.data())
def test_repeated_samples_fit_as_the_samples_once(fit, dim, data):
    """Copies closer than a micrometre with targets as close are one point: each copy is
    reported in the group of its original, and the fit is the fit without the copies."""
    (local, remote), (local2, remote2), picks = data.draw(_with_repeats(dim), label="scene")
    fit = {"direct": DirectMapping.fit, "iterative": IterativeMapping.fit}[fit]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an unconverged fit warns alike with or without
        m, ref = fit(local2, remote2), fit(local, remote)
    n = len(local)
    groups = m.fit_report.merged_points
    for j, i in enumerate(picks):
        assert any(i in g and n + j in g for g in groups), (i, n + j, groups)
    # Less the copies, the groups are the scene's own repeats (equal offsets).
    own = [[i for i in g if i < n] for g in groups]
    assert [g for g in own if len(g) > 1] == ref.fit_report.merged_points
    seed = data.draw(st.integers(0, 2**31 - 1), label="query seed")
    p, q, _, _ = _queries(local, seed)
    for a, b in zip(m.forward(p, q), ref.forward(p, q), strict=True):
        np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------------- flow

#: The flow trains for this many steps only: the contract holds for any weights, trained
#: or not, and a few hundred steps already bend the map well away from the identity.
FLOW_STEPS = 150


@pytest.mark.parametrize("dim", [2, 3])
@settings(max_examples=3, **SETTINGS)
@given(data=st.data())
@pytest.mark.slow
def test_flow_mapping_contract_on_random_scenes(dim, data):
    local, remote = data.draw(scenes(dim), label="scene")
    seed = data.draw(st.integers(0, 2**31 - 1), label="query seed")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the step budget ends training
        m = FlowMapping.fit(local, remote, max_steps=FLOW_STEPS, max_seconds=120, progress=False)
    # Training moved it: the map is not the identity plus an offset any more.
    J = m.jacobian(local.positions)
    assert np.abs(J - np.eye(dim)).max() > 1e-3
    check_contract(m, local, seed)
