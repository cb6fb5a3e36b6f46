"""IterativeMapping specifics: the layer formulas, the fit's bounds and stopping rules."""

import warnings

import numpy as np
import pytest
from test_contract import fit_errors, fitted

from drake_teleop.mappings import (
    DirectMapping,
    FlowMapping,
    IterativeMapping,
    Poses,
)
from drake_teleop.mappings import quaternion as quat
from drake_teleop.tasks.toy2d.scene import toy_objects, toy_poses


def two_layer_mapping():
    """Layer 1: rotation about z by 0.8 rad at (0.2, 0) then translation; layer 2: a
    translation only, centred where layer 1 moves things."""
    c1 = np.array([[0.0, 0.0], [0.3, 0.1]])
    v1 = np.array([[0.2, 0.1], [-0.1, 0.05]])
    rho1 = np.array([2.0, 3.0])
    c2 = np.array([[0.2, 0.0], [0.0, 0.0]])
    r2 = np.array([[0.0, 0.0, 0.4], [0.0, 0.0, 0.0]])
    rho2 = np.array([1.5, 0.0])
    return IterativeMapping(c1, v1, rho1, c2, r2, rho2)


def test_layers_compose_as_the_paper_writes():
    m = two_layer_mapping()
    x = np.array([0.25, -0.1])
    q = quat.from_yaw(0.3)
    # By hand: z1 = x + k1(x) v1_1, z2 = z1 + k2(z1) v1_2; g = v2 ** k(x), v2 = exp(r2).
    z1 = x + np.exp(-4.0 * np.sum(x**2)) * np.array([0.2, 0.1])
    z2 = z1 + np.exp(-9.0 * np.sum((z1 - [0.3, 0.1]) ** 2)) * np.array([-0.1, 0.05])
    k = np.exp(-2.25 * np.sum((x - [0.2, 0.0]) ** 2))
    g = quat.from_yaw(0.8 * k)
    p2, q2 = m.forward(x, q)
    np.testing.assert_allclose(p2, z2, atol=1e-15)
    np.testing.assert_allclose(quat.to_yaw(q2), 0.3 + 0.8 * k, atol=1e-14)
    np.testing.assert_allclose(quat.angle(q2, quat.multiply(g, q)), 0.0, atol=1e-7)


def test_rotation_kernel_sees_position_before_its_translation():
    # A rotation centred where the translation of the same layer moves the point: the
    # kernel must use z_{j-1}, the position before that translation.
    m = IterativeMapping(
        c1=[[0.0, 0.0]],
        v1=[[0.3, 0.0]],
        rho1=[1.0],
        c2=[[0.0, 0.0]],
        r2=[[0, 0, 0.5]],
        rho2=[5.0],
    )
    _, q2 = m.forward(np.zeros(2), quat.IDENTITY)
    np.testing.assert_allclose(quat.to_yaw(q2), 1.0, atol=1e-14)  # k = 1 at z_0 = c2


def test_constructor_rejects_layers_that_are_not_diffeomorphisms():
    with pytest.raises(ValueError, match="diffeomorphism bound"):
        IterativeMapping([[0.0, 0.0]], [[1.0, 0.0]], [1.2], [[0.0, 0.0]], [[0, 0, 0]], [0.0])


def test_fit_moves_orientation_toward_the_target():
    # One pair only differs in orientation: the first rotation must turn toward it by
    # beta_orientation of the way (the paper's printed direction turns away).
    local = Poses(np.array([[0.0, 0.0], [1.0, 0.0]]), quat.from_yaw(np.zeros(2)))
    remote = Poses(np.array([[0.0, 0.0], [1.0, 0.0]]), quat.from_yaw(np.array([0.6, 0.0])))
    with pytest.warns(UserWarning, match="max_kernels=1"):
        m = IterativeMapping.fit(local, remote, beta_orientation=0.9, max_kernels=1, patience=None)
    # log v2 = beta * log(target offset) = 0.9 * (0.6 / 2) about +z.
    r2 = m._arrays()["r2"][0]
    np.testing.assert_allclose(r2, [0.0, 0.0, 0.9 * 0.3], atol=1e-15)


def test_far_from_the_objects_the_mapping_is_the_identity():
    _, _, m = fitted("iterative", "toy-10")
    far = np.array([[5.0, 5.0], [-4.0, 0.5], [0.5, -6.0]])
    q = quat.from_yaw(np.array([0.3, -1.0, 2.0]))
    p2, q2 = m.forward(far, q)
    np.testing.assert_allclose(p2, far, atol=1e-12)
    np.testing.assert_allclose(quat.angle(q2, q), 0.0, atol=1e-7)
    np.testing.assert_allclose(m.jacobian(far), np.broadcast_to(np.eye(2), (3, 2, 2)), atol=1e-12)
    np.testing.assert_allclose(m.backward(p2, q2)[0], far, atol=1e-12)


@pytest.mark.parametrize("scene", ["toy-1", "toy-10", "2d-a", "3d-b"])
def test_fitted_layers_respect_the_bounds(scene):
    local, _, m = fitted("iterative", scene)
    a = m._arrays()
    vn = np.linalg.norm(a["v1"], axis=1)
    has = vn > 0
    # The paper's bound with the default mu = 0.6: rho1 ||v1|| < mu e^(1/2) / sqrt(2).
    assert np.all(a["rho1"][has] * vn[has] < 0.6 * np.sqrt(np.e / 2) * (1 + 1e-12))
    # rho2 in [0.01 / L, 3 / d] (fit docstring), recomputed here from the local points:
    # L the bounding-box diagonal, d the smallest distance between two of them.
    x = local.positions
    dist = np.linalg.norm(x[:, None] - x[None], axis=-1)
    d_min = dist[dist > 0].min()
    diagonal = np.linalg.norm(x.max(0) - x.min(0))
    rho2 = a["rho2"][a["rho2"] > 0]
    assert rho2.size > 0
    assert np.all(rho2 >= 0.01 / diagonal * (1 - 1e-9)) and np.all(rho2 <= 3.0 / d_min * (1 + 1e-9))
    # Every layer is in the file; a converged fit keeps all the layers it tried.
    assert m.fit_report.kernels == len(a["rho1"]) == m.fit_report.iterations


def test_toy_scene_converges_with_paper_settings():
    for ns in (1, 10, 100):
        local, remote, _ = toy_poses(ns)
        m = IterativeMapping.fit(local, remote)
        ep, eq = fit_errors(m, local, remote)
        assert ep.mean() <= 1e-3 and eq.mean() <= 0.025, ns
        assert m.fit_report.converged and m.fit_report.extra["stopped"] == "converged"


def test_neighbours_turned_opposite_ways_converge():
    # Found by the property tests: four objects 0.4-0.5 m apart, not moved, turned by -1.0,
    # +0.75, -0.25 and +1.0 rad. Brent's search of the rotation width settled on a wide
    # kernel that turned every object (a local minimum, worse than no layer), and the fit
    # stalled at a mean error of 0.525 rad; the narrowest kernel fixes one object at a time.
    p = np.array([[0.0, 0.75], [1.0, 0.125], [0.53125, 0.125], [0.125, 0.375]])
    turns = np.array([-1.0, 0.75, -0.25, 1.0])
    local, remote = Poses(p), Poses(p, quat.from_yaw(turns))
    m = IterativeMapping.fit(local, remote)
    ep, eq = fit_errors(m, local, remote)
    assert ep.max() == 0.0 and eq.mean() <= 0.025
    assert m.fit_report.converged


def test_progress_bar_gives_the_same_fit(capsys):
    # 600 layers: the progress bar's 256-layer chunks and the default 1024-layer chunk
    # must continue the same state.
    rng = np.random.default_rng(1)
    p = rng.uniform(0, 1, (80, 2))
    local, remote = Poses(p), Poses(p + rng.normal(scale=0.02, size=p.shape))
    kw = {"patience": None, "max_kernels": 600}
    with pytest.warns(UserWarning, match="max_kernels=600"):
        a = IterativeMapping.fit(local, remote, progress=True, **kw)
    with pytest.warns(UserWarning, match="max_kernels=600"):
        b = IterativeMapping.fit(local, remote, **kw)
    assert "iterative fit" in capsys.readouterr().err
    assert a.fit_report.iterations == 600 and a.num_kernels > 0
    for name, arr in a._arrays().items():
        np.testing.assert_array_equal(arr, b._arrays()[name], err_msg=name)


def test_evaluation_leaves_its_inputs_alone():
    _, _, m = fitted("iterative", "toy-10")
    rng = np.random.default_rng(2)
    p = rng.uniform(0, 1, (7, 2))
    q = quat.from_yaw(rng.uniform(-3, 3, 7))
    v = rng.normal(size=(7, 2))
    w = np.zeros((7, 3))
    w[:, 2] = rng.normal(size=7)
    before = [a.copy() for a in (p, q, v, w)]
    m.forward(p, q)
    m.backward(p, q)
    m.jacobian(p)
    m.forward_velocity(p, q, v, w)
    m.backward_velocity(p, q, v, w)
    m._derivatives(p)
    for a, b in zip((p, q, v, w), before, strict=True):
        np.testing.assert_array_equal(a, b)


def test_fit_kernels_drop_a_cache_older_than_the_helpers_they_compile_in(tmp_path):
    import os

    from drake_teleop.mappings.iterative import _fit_kernels as fit_kern

    module, helpers = tmp_path / "_iterative_fit_kernels.py", tmp_path / "_iterative_kernels.py"
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    old = [
        cache / "_iterative_fit_kernels._objective-21.py311.nbi",
        cache / "_iterative_fit_kernels._objective-21.py311.1.nbc",
    ]
    other = cache / "_iterative_kernels.pose-10.py311.nbi"  # another module's: kept
    for f in (module, *old, other):
        f.write_text("x")
        os.utime(f, (1000.0, 1000.0))
    helpers.write_text("edited")
    os.utime(helpers, (2000.0, 2000.0))
    assert sorted(fit_kern.drop_stale_cache(module, helpers, cache)) == sorted(old)
    assert not any(f.exists() for f in old) and other.exists()
    # A cache newer than the helpers (compiled after the edit) stays.
    fresh = cache / "_iterative_fit_kernels._objective-21.py311.nbi"
    fresh.write_text("x")
    os.utime(fresh, (3000.0, 3000.0))
    assert fit_kern.drop_stale_cache(module, helpers, cache) == [] and fresh.exists()


def _circles_sampled_as_the_authors_do(n_s: int) -> tuple[Poses, Poses]:
    """Each toy object's circumscribed circle at ``linspace(0, 2 pi, n_s)``: a closed curve
    sampled so repeats its first point up to rounding (sin(2 pi) = -2.4e-16)."""
    lp, rp, ly, ry = [], [], [], []
    for obj in toy_objects():
        theta = np.linspace(0.0, 2.0 * np.pi, n_s)
        pts = np.abs(obj.outline).max() * np.stack([np.cos(theta), np.sin(theta)], axis=1)
        for xy, yaw, P, Y in (
            (obj.local_xy, obj.local_yaw, lp, ly),
            (obj.remote_xy, obj.remote_yaw, rp, ry),
        ):
            c, s = np.cos(yaw), np.sin(yaw)
            P.append(pts @ np.array([[c, -s], [s, c]]).T + xy)
            Y.append(np.full(n_s, yaw))
    return (
        Poses.from_yaw(np.vstack(lp), np.concatenate(ly)),
        Poses.from_yaw(np.vstack(rp), np.concatenate(ry)),
    )


@pytest.mark.parametrize("n_s", [1, 10, 100])
def test_the_toy_scene_sampled_as_the_authors_do_fits_at_every_n_s(n_s):
    local, remote = _circles_sampled_as_the_authors_do(n_s)
    p = local.positions.reshape(5, n_s, 2)
    gaps = np.linalg.norm(p[:, 0] - p[:, -1], axis=1)
    assert n_s == 1 or 0.0 < gaps.max() < 1e-15  # the repeats are not all exact
    m = IterativeMapping.fit(local, remote)
    # Each object's first and last samples are one point; nothing else is merged.
    expected = [] if n_s == 1 else [[k * n_s, k * n_s + n_s - 1] for k in range(5)]
    assert m.fit_report.merged_points == expected
    assert m.fit_report.converged
    ep, _ = fit_errors(m, local, remote)  # over every input point, the repeats included
    assert ep.mean() <= 1e-3
    for fit in (DirectMapping.fit, lambda a, b: FlowMapping.fit(a, b, max_steps=3)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # three flow steps do not converge
            assert fit(local, remote).fit_report.merged_points == expected
