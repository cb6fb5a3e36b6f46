"""Bad input: every case raises a clear error naming the problem."""

import contextlib
import functools
import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from drake_teleop.mappings import (
    DirectMapping,
    FlowMapping,
    IterativeMapping,
    MappingFileError,
    MappingInputError,
    Poses,
    load_mapping,
)
from drake_teleop.mappings import quaternion as quat
from drake_teleop.mappings.base import (
    FILE_FORMAT,
    FILE_VERSION,
)


def scene(n=4, dim=2, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 1, (n, dim))
    if dim == 2:
        q = quat.from_yaw(rng.uniform(-1, 1, n))
        q2 = quat.from_yaw(rng.uniform(-1, 1, n))
    else:
        q = quat.normalize(rng.normal(size=(n, 4)))
        q2 = quat.normalize(rng.normal(size=(n, 4)))
    return Poses(p, q), Poses(p + rng.normal(scale=0.05, size=p.shape), q2)


@pytest.fixture(scope="module")
def fitted():
    return IterativeMapping.fit(*scene())


# ----------------------------------------------------------------------------- Poses


def test_poses_accepts_good_input_and_defaults_to_identity():
    p = Poses(np.zeros((3, 3)))
    np.testing.assert_array_equal(p.quaternions, np.tile(quat.IDENTITY, (3, 1)))
    assert len(p) == 3 and p.dim == 3
    with pytest.raises(ValueError):
        p.positions[0, 0] = 1.0  # read-only


@pytest.mark.parametrize("shape", [(4,), (4, 1), (4, 4), (0, 2), (2, 3, 1)])
def test_poses_rejects_bad_dimension(shape):
    with pytest.raises(MappingInputError, match="D in"):
        Poses(np.zeros(shape))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_poses_rejects_non_finite(bad):
    p = np.zeros((3, 2))
    p[1, 0] = bad
    with pytest.raises(MappingInputError, match=r"non-finite.*\(1, 0\)"):
        Poses(p)
    q = np.tile(quat.IDENTITY, (3, 1))
    q[2, 3] = bad
    with pytest.raises(MappingInputError, match="non-finite"):
        Poses(np.zeros((3, 3)), q)


def test_quaternions_normalised_within_tolerance_rejected_beyond():
    q = np.tile(quat.IDENTITY, (2, 1)) * (1 + 9e-5)
    np.testing.assert_allclose(
        np.linalg.norm(Poses(np.zeros((2, 3)), q).quaternions, axis=1), 1.0, atol=1e-15
    )
    # Data rounded to six decimals is accepted, and normalised.
    rng = np.random.default_rng(0)
    r = rng.normal(size=(50, 4))
    r = np.round(r / np.linalg.norm(r, axis=1, keepdims=True), 6)
    assert np.abs(np.linalg.norm(r, axis=1) - 1).max() > 1e-7  # really off unit
    np.testing.assert_allclose(
        np.linalg.norm(Poses(np.zeros((50, 3)), r).quaternions, axis=1), 1.0, atol=1e-15
    )
    q[1] *= 1.0 + 2e-4
    with pytest.raises(MappingInputError, match=r"quaternions\[1\] has norm"):
        Poses(np.zeros((2, 3)), q)


def test_quaternion_shape_and_count_checked():
    with pytest.raises(MappingInputError, match=r"shape \(M, 4\)"):
        Poses(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(MappingInputError, match="3 rows but the positions have 2"):
        Poses(np.zeros((2, 3)), np.tile(quat.IDENTITY, (3, 1)))


def test_planar_poses_need_rotations_about_z():
    q = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.3)
    with pytest.raises(MappingInputError, match="not a rotation about z"):
        Poses(np.zeros((1, 2)), q[None])


# ----------------------------------------------------------------------------- fit data

# The flow gets a tiny step budget: its checks must raise before any training, and if they
# did not, the test fails in a moment instead of training for minutes.
FITS = [
    IterativeMapping.fit,
    DirectMapping.fit,
    functools.partial(FlowMapping.fit, max_steps=5, progress=False),
]


@pytest.mark.parametrize("fit", FITS)
def test_fit_rejects_mismatched_counts(fit):
    local, remote = scene(4)
    with pytest.raises(MappingInputError, match="local has 4 poses but remote has 3"):
        fit(local, Poses(remote.positions[:3], remote.quaternions[:3]))


@pytest.mark.parametrize("fit", FITS)
def test_fit_rejects_fewer_than_two(fit):
    local, remote = scene(1)
    with pytest.raises(MappingInputError, match="at least 2"):
        fit(local, remote)


@pytest.mark.parametrize("fit", FITS)
def test_fit_rejects_mixed_dimensions(fit):
    local, _ = scene(4, dim=2)
    _, remote = scene(4, dim=3)
    with pytest.raises(MappingInputError, match="2D but remote poses are 3D"):
        fit(local, remote)


@pytest.mark.parametrize("fit", FITS)
def test_fit_rejects_non_poses(fit):
    _, remote = scene(4)
    with pytest.raises(MappingInputError, match="must be a Poses"):
        fit(np.zeros((4, 2)), remote)


@pytest.mark.parametrize("fit", FITS)
def test_fit_rejects_one_point_with_two_targets(fit):
    local, remote = scene(4)
    lp = local.positions.copy()
    lp[3] = lp[1]
    with pytest.raises(
        MappingInputError, match=r"local poses 1 and 3 are 0 m apart .* different remote targets"
    ):
        fit(Poses(lp, local.quaternions), remote)


@pytest.mark.parametrize("fit", FITS)
@pytest.mark.parametrize("gap", [1e-120, 2.2e-309, 5.55e-17, 1e-8, 9e-7])
def test_coinciding_points_with_agreeing_targets_are_one_point(fit, gap):
    """Points closer than a micrometre, whose targets agree within one, are merged by every
    fit and reported; the fit then equals the fit without the copy. Found by the property
    tests: points 1e-120 m apart once let the iterative fit choose rotation kernels 1e-102 m
    wide, and 2.2e-309 m apart their distance underflowed to 0."""
    local, remote = scene(4)
    lp, rp = local.positions.copy(), remote.positions.copy()
    lp[1, 0] = 0.0  # so that a gap of 1e-120 is representable
    copy_l = np.vstack([lp, lp[1] + [gap, 0.0]])
    copy_r = np.vstack([rp, rp[1] + [0.0, gap]])
    assert np.any(copy_l[4] != copy_l[1])
    lq = np.vstack([local.quaternions, local.quaternions[1]])
    rq = np.vstack([remote.quaternions, remote.quaternions[1]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the flow's 5 steps do not converge
        m = fit(Poses(copy_l, lq), Poses(copy_r, rq))
        ref = fit(Poses(lp, local.quaternions), Poses(rp, remote.quaternions))
    assert m.fit_report.merged_points == [[1, 4]]
    assert ref.fit_report.merged_points == []
    x = np.random.default_rng(1).uniform(0, 1, (20, 2))
    q = quat.from_yaw(np.linspace(-1.0, 1.0, 20))
    for a, b in zip(m.forward(x, q), ref.forward(x, q), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("fit", FITS)
def test_coinciding_points_with_conflicting_targets_are_refused(fit):
    local, remote = scene(4)
    lp, rp = local.positions.copy(), remote.positions.copy()
    lp[3], rp[3] = lp[1] + [3e-7, 0.0], rp[1] + [2e-6, 0.0]
    with pytest.raises(
        MappingInputError,
        match=r"^local poses 1 and 3 are 3e-07 m apart \(closer than 1e-06 m: one point\) "
        r"but have different remote targets \(position differs by 2e-06 m",
    ):
        fit(Poses(lp, local.quaternions), Poses(rp, remote.quaternions))
    # An orientation offset that differs is a conflict too; a free orientation is not.
    rp[3] = rp[1]
    q = remote.quaternions.copy()
    q[3] = quat.multiply(quat.from_yaw(np.array([1e-3])), q[1:2])[0]
    lq = local.quaternions.copy()
    lq[3] = lq[1]
    with pytest.raises(MappingInputError, match="orientation offset by 0.001 rad"):
        fit(Poses(lp, lq), Poses(rp, q))
    w = [1.0, 1.0, 1.0, 0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = fit(Poses(lp, lq, w), Poses(rp, q, w))
    assert m.fit_report.merged_points == [[1, 3]]


def test_fit_accepts_repeated_point_with_same_target():
    local, remote = scene(4)
    lp, rp = local.positions.copy(), remote.positions.copy()
    lq, rq = local.quaternions.copy(), remote.quaternions.copy()
    lp[3], rp[3], lq[3], rq[3] = lp[1], rp[1], lq[1], rq[1]
    m = IterativeMapping.fit(Poses(lp, lq), Poses(rp, rq))
    assert m.fit_report.converged and m.fit_report.merged_points == [[1, 3]]
    p2, q2 = m.forward(lp, lq)
    assert np.linalg.norm(p2 - rp, axis=1).mean() <= 1e-3
    assert np.abs(p2[3] - p2[1]).max() == 0.0 and np.abs(q2[3] - q2[1]).max() == 0.0


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"mu": 1.0}, "mu"),
        ({"mu": 0.0}, "mu"),
        ({"beta_position": 1.5}, "beta_position"),
        ({"beta_orientation": 0.0}, "beta_orientation"),
        ({"position_tolerance": -1e-3}, "position_tolerance"),
        ({"orientation_tolerance": np.nan}, "orientation_tolerance"),
        ({"mu": "fast"}, "mu"),
        ({"max_kernels": 0}, "max_kernels"),
        ({"max_kernels": 2.5}, "max_kernels"),
        ({"patience": 0}, "patience"),
    ],
)
def test_iterative_fit_rejects_bad_settings(kwargs, name):
    with pytest.raises(MappingInputError, match=name):
        IterativeMapping.fit(*scene(), **kwargs)


def test_iterative_fit_warns_at_kernel_cap():
    local, remote = scene(30, seed=3)
    with pytest.warns(UserWarning, match=r"max_kernels=2 .*position error"):
        m = IterativeMapping.fit(local, remote, max_kernels=2)
    r = m.fit_report
    assert not r.converged and r.iterations == 2 and r.extra["stopped"] == "max_kernels"
    assert r.kernels == m.num_kernels <= 2
    assert r.position_error_m > 1e-3 or r.orientation_error_rad > 0.025


def unfittable_scene():
    """Dense points with unrelated 5 cm displacements: the bound on rho1 keeps every
    translation kernel wider than the point spacing, so greedy steps only add error."""
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 1, (200, 2))
    return Poses(p), Poses(p + rng.normal(scale=0.05, size=p.shape))


def test_iterative_fit_gives_up_without_progress_and_keeps_the_best():
    local, remote = unfittable_scene()
    start = np.linalg.norm(local.positions - remote.positions, axis=1).mean()
    with pytest.warns(UserWarning, match=r"no progress for patience=50 layers.*position error"):
        m = IterativeMapping.fit(local, remote, patience=50)
    r = m.fit_report
    assert not r.converged and r.extra["stopped"] == "no progress"
    assert 50 <= r.iterations < 1000 and r.kernels < r.iterations
    # Cut back to the best state, never worse than doing nothing.
    assert r.position_error_m <= start
    with pytest.warns(UserWarning, match="max_kernels=300"):
        longer = IterativeMapping.fit(local, remote, patience=None, max_kernels=300)
    assert longer.fit_report.iterations == 300
    assert longer.fit_report.position_error_m == pytest.approx(r.position_error_m)


# ----------------------------------------------------------------------------- evaluation


def test_evaluation_rejects_wrong_shapes(fitted):
    q = quat.from_yaw(0.1)
    with pytest.raises(MappingInputError, match=r"p must have shape \(M, 2\)"):
        fitted.forward(np.zeros(3), q)
    with pytest.raises(MappingInputError, match=r"p must have shape"):
        fitted.forward(np.zeros((2, 2, 2)), q)
    with pytest.raises(MappingInputError, match="q has 1 rows but the positions have 2"):
        fitted.forward(np.zeros((2, 2)), q)
    with pytest.raises(MappingInputError, match=r"p2 must have shape"):
        fitted.backward(np.zeros((1, 3)), q)
    with pytest.raises(MappingInputError, match=r"p must have shape"):
        fitted.jacobian(np.zeros((0, 2)))
    with pytest.raises(MappingInputError, match=r"v must have shape \(1, 2\)"):
        fitted.forward_velocity(np.zeros(2), q, np.zeros(3), np.zeros(3))
    with pytest.raises(MappingInputError, match=r"w must have shape \(1, 3\)"):
        fitted.forward_velocity(np.zeros(2), q, np.zeros(2), np.zeros(2))
    with pytest.raises(MappingInputError, match=r"w2 must have shape \(2, 3\)"):
        fitted.backward_velocity(
            np.zeros((2, 2)), np.tile(q, (2, 1)), np.zeros((2, 2)), np.zeros(3)
        )


def test_evaluation_rejects_non_finite_and_non_unit(fitted):
    q = quat.from_yaw(0.1)
    with pytest.raises(MappingInputError, match="p contains a non-finite"):
        fitted.forward(np.array([0.1, np.nan]), q)
    with pytest.raises(MappingInputError, match="v contains a non-finite"):
        fitted.forward_velocity(np.zeros(2), q, np.array([np.inf, 0.0]), np.zeros(3))
    with pytest.raises(MappingInputError, match="norm"):
        fitted.forward(np.zeros(2), 2 * q)
    with pytest.raises(MappingInputError, match="rotation about z"):
        fitted.backward(np.zeros(2), quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), 0.2))


def test_single_and_batch_shapes(fitted):
    p2, q2 = fitted.forward(np.array([0.3, 0.4]), quat.from_yaw(0.2))
    assert p2.shape == (2,) and q2.shape == (4,)
    P2, Q2 = fitted.forward(np.full((5, 2), 0.3), np.tile(quat.from_yaw(0.2), (5, 1)))
    assert P2.shape == (5, 2) and Q2.shape == (5, 4)
    assert fitted.jacobian(np.array([0.3, 0.4])).shape == (2, 2)
    v2, w2 = fitted.forward_velocity(np.zeros(2), quat.IDENTITY, np.ones(2), np.ones(3))
    assert v2.shape == (2,) and w2.shape == (3,)


# ----------------------------------------------------------------------------- files


def test_save_refuses_to_overwrite(tmp_path, fitted):
    path = tmp_path / "m.npz"
    path.write_bytes(b"user data")
    with pytest.raises(FileExistsError, match="overwrite=True"):
        fitted.save(path)
    assert path.read_bytes() == b"user data"
    fitted.save(path, overwrite=True)
    assert isinstance(load_mapping(path), IterativeMapping)


def test_load_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_mapping(tmp_path / "nothing.npz")


def test_load_rejects_garbage(tmp_path):
    path = tmp_path / "garbage.npz"
    path.write_bytes(b"\x00not a zip file at all" * 10)
    with pytest.raises(MappingFileError, match="not a readable"):
        load_mapping(path)


def _open_paths() -> set[str]:
    """The files this process holds open (Linux: /proc/self/fd)."""
    fds = Path("/proc/self/fd")
    out = set()
    for fd in fds.iterdir():
        with contextlib.suppress(OSError):
            out.add(os.readlink(fd))
    return out


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc/self/fd")
@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9, 0.999])
def test_load_of_a_truncated_file_closes_it_and_says_so_in_one_line(tmp_path, keep):
    path = tmp_path / "truncated.npz"
    DirectMapping.identity(3).save(path)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(MappingFileError, match="not a readable drake_teleop mapping") as e:
        load_mapping(path)
    assert "\n" not in str(e.value) and str(path) in str(e.value)
    # Closed at once, not when the garbage collector finds the handle: the exception (and
    # its frames) are still alive here.
    assert str(path.resolve()) not in _open_paths()


def test_load_rejects_foreign_npz(tmp_path):
    path = tmp_path / "foreign.npz"
    np.savez(path, x=np.arange(3))
    with pytest.raises(MappingFileError, match="no metadata"):
        load_mapping(path)
    np.savez(path, meta=np.array(json.dumps({"format": "someone.else", "version": 1})))
    with pytest.raises(MappingFileError, match="not a drake_teleop mapping file"):
        load_mapping(path)


def test_load_rejects_pickled_objects(tmp_path):
    path = tmp_path / "pickle.npz"
    np.savez(path, meta=np.array([{"format": FILE_FORMAT}], dtype=object))
    with pytest.raises(MappingFileError):
        load_mapping(path)


def _rewrite(src, dst, *, meta_update=None, arrays_update=None, drop=()):
    with np.load(src, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"][()]))
        arrays = {k: z[k] for k in z.files if k != "meta"}
    meta.update(meta_update or {})
    arrays.update({f"a_{k}": v for k, v in (arrays_update or {}).items()})
    for k in drop:
        arrays.pop(f"a_{k}")
    np.savez(dst, meta=np.array(json.dumps(meta)), **arrays)
    return dst


def test_load_rejects_other_version_and_unknown_kind(tmp_path, fitted):
    src = fitted.save(tmp_path / "ok.npz")
    path = _rewrite(src, tmp_path / "v.npz", meta_update={"version": FILE_VERSION + 1})
    with pytest.raises(MappingFileError, match="version"):
        load_mapping(path)
    path = _rewrite(src, tmp_path / "k.npz", meta_update={"kind": "teleporter"})
    with pytest.raises(MappingFileError, match="unknown mapping kind 'teleporter'"):
        load_mapping(path)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"drop": ["rho2"]}, "lacks arrays"),
        ({"arrays_update": {"c1": np.zeros((3, 3))}}, "c1 has shape"),
        ({"arrays_update": {"v1": np.zeros((1, 2))}}, "v1 must have shape"),
        ({"arrays_update": {"r2": np.full((1, 3), np.nan)}}, "r2"),
        ({"arrays_update": {"c2": np.array(["a"])}}, "non-numeric"),
        ({"meta_update": {"dim": 3}}, "c1 has shape"),
    ],
)
def test_load_rejects_corrupt_iterative_arrays(tmp_path, fitted, change, match):
    src = fitted.save(tmp_path / "ok.npz")
    path = _rewrite(src, tmp_path / "bad.npz", **change)
    with pytest.raises(MappingFileError, match=match):
        load_mapping(path)


def test_load_rejects_rho_breaking_the_diffeomorphism_bound(tmp_path, fitted):
    src = fitted.save(tmp_path / "ok.npz")
    v1 = fitted._arrays()["v1"]
    rho1 = fitted._arrays()["rho1"].copy()
    j = int(np.flatnonzero(rho1)[0])
    rho1[j] = 2.0 * np.sqrt(np.e / 2) / np.linalg.norm(v1[j])
    path = _rewrite(src, tmp_path / "bad.npz", arrays_update={"rho1": rho1})
    with pytest.raises(MappingFileError, match="diffeomorphism bound"):
        load_mapping(path)


def test_load_restores_what_was_saved(tmp_path, fitted):
    m = load_mapping(fitted.save(tmp_path / "m.npz"))
    assert m.fit_report == fitted.fit_report
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = np.array([[0.2, 0.3], [0.9, 0.1]])
        q = quat.from_yaw(np.array([0.1, -0.4]))
        for a, b in zip(m.forward(p, q), fitted.forward(p, q), strict=True):
            np.testing.assert_array_equal(a, b)
