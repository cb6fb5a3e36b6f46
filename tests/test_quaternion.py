"""The quaternion toolkit: log/exp, power, rotation, distance and matrix conversions."""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RotationMatrix

from drake_teleop.mappings import quaternion as quat


def random_quaternions(rng, n):
    return quat.normalize(rng.normal(size=(n, 4)))


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def test_conventions_match_drake(rng):
    """An outside reference for the [w, x, y, z] Hamilton convention: Drake's Quaternion,
    AngleAxis and RotationMatrix (the checks below only hold the toolkit to itself)."""
    for qa, qb, v in zip(
        random_quaternions(rng, 20),
        random_quaternions(rng, 20),
        rng.normal(size=(20, 3)),
        strict=True,
    ):
        A, B = Quaternion(qa), Quaternion(qb)
        np.testing.assert_allclose(quat.multiply(qa, qb), A.multiply(B).wxyz(), atol=1e-14)
        np.testing.assert_allclose(quat.to_matrix(qa), RotationMatrix(A).matrix(), atol=1e-14)
        np.testing.assert_allclose(quat.rotate(qa, v), RotationMatrix(A).multiply(v), atol=1e-14)
        np.testing.assert_allclose(quat.conjugate(qa), A.inverse().wxyz(), atol=1e-14)
        relative = RotationMatrix(A).inverse().multiply(RotationMatrix(B))
        np.testing.assert_allclose(quat.angle(qa, qb), relative.ToAngleAxis().angle(), atol=1e-9)
        axis, theta = v / np.linalg.norm(v), np.linalg.norm(v) % np.pi
        np.testing.assert_allclose(
            quat.canonical(quat.from_axis_angle(axis, theta)),
            quat.canonical(AngleAxis(theta, axis).quaternion().wxyz()),
            atol=1e-14,
        )
        np.testing.assert_allclose(quat.exp(0.5 * theta * axis), quat.from_axis_angle(axis, theta))


def test_multiply_matches_rotation_matrix_product(rng):
    a, b = random_quaternions(rng, 50), random_quaternions(rng, 50)
    np.testing.assert_allclose(
        quat.to_matrix(quat.multiply(a, b)), quat.to_matrix(a) @ quat.to_matrix(b), atol=1e-12
    )


def test_conjugate_is_inverse(rng):
    q = random_quaternions(rng, 20)
    e = quat.multiply(q, quat.conjugate(q))
    np.testing.assert_allclose(e, np.tile(quat.IDENTITY, (20, 1)), atol=1e-14)


def test_exp_inverts_log_up_to_sign(rng):
    q = random_quaternions(rng, 100)
    r = quat.log(q)
    assert np.all(np.linalg.norm(r, axis=1) <= np.pi / 2 + 1e-12)
    np.testing.assert_allclose(quat.exp(r), quat.canonical(q), atol=1e-12)


def test_log_treats_q_and_minus_q_alike(rng):
    q = random_quaternions(rng, 50)
    np.testing.assert_allclose(quat.log(q), quat.log(-q), atol=1e-14)
    np.testing.assert_allclose(quat.distance(q, -q), 0.0, atol=1e-7)


def test_log_of_identity_and_tiny_rotations():
    np.testing.assert_array_equal(quat.log(quat.IDENTITY), np.zeros(3))
    q = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), 1e-9)
    np.testing.assert_allclose(quat.log(q), [0, 0, 0.5e-9], rtol=1e-9)
    np.testing.assert_allclose(quat.exp(np.array([0.0, 0.0, 0.5e-9])), q, atol=1e-18)


def test_log_is_half_angle_times_axis():
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    q = quat.from_axis_angle(axis, 1.2)
    np.testing.assert_allclose(quat.log(q), 0.6 * axis, atol=1e-14)


def test_power_is_shortest_slerp_from_identity(rng):
    q = random_quaternions(rng, 30)
    np.testing.assert_allclose(quat.power(q, np.ones(30)), quat.canonical(q), atol=1e-12)
    np.testing.assert_allclose(quat.power(q, np.zeros(30)), np.tile(quat.IDENTITY, (30, 1)))
    half = quat.power(q, np.full(30, 0.5))
    np.testing.assert_allclose(
        quat.canonical(quat.multiply(half, half)), quat.canonical(q), atol=1e-12
    )
    # Shortest path: the angle of q**t is t times the angle of q (at most pi).
    np.testing.assert_allclose(
        quat.angle(quat.power(q, np.full(30, 0.3)), quat.IDENTITY),
        0.3 * quat.angle(q, quat.IDENTITY),
        atol=1e-12,
    )
    np.testing.assert_allclose(quat.power(-q, np.full(30, 0.3)), quat.power(q, np.full(30, 0.3)))


def test_rotate_matches_matrix(rng):
    q = random_quaternions(rng, 40)
    v = rng.normal(size=(40, 3))
    np.testing.assert_allclose(
        quat.rotate(q, v), np.einsum("mij,mj->mi", quat.to_matrix(q), v), atol=1e-12
    )
    np.testing.assert_allclose(quat.rotate(-q, v), quat.rotate(q, v), atol=1e-12)


def test_distance_and_angle(rng):
    axis = np.array([0.0, 1.0, 0.0])
    a = quat.from_axis_angle(axis, 0.2)
    b = quat.from_axis_angle(axis, 1.1)
    np.testing.assert_allclose(quat.distance(a, b), 0.45, atol=1e-14)
    np.testing.assert_allclose(quat.angle(a, b), 0.9, atol=1e-14)
    # The full angle of rotations more than pi apart wraps to the short way round.
    c = quat.from_axis_angle(axis, 0.2 + 1.5 * np.pi)
    np.testing.assert_allclose(quat.angle(a, c), 0.5 * np.pi, atol=1e-12)
    q = random_quaternions(rng, 20)
    p = random_quaternions(rng, 20)
    np.testing.assert_allclose(quat.distance(q, p), quat.distance(p, q), atol=1e-12)


def test_matrix_round_trip(rng):
    q = random_quaternions(rng, 200)
    R = quat.to_matrix(q)
    np.testing.assert_allclose(
        R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(quat.from_matrix(R), quat.canonical(q), atol=1e-12)
    np.testing.assert_allclose(quat.from_matrix(quat.to_matrix(-q)), quat.canonical(q), atol=1e-12)


def test_from_matrix_near_half_turns():
    # Shepperd's method must stay accurate where w is close to 0.
    for axis in np.eye(3):
        q = quat.from_axis_angle(axis, np.pi - 1e-9)
        np.testing.assert_allclose(
            quat.angle(quat.from_matrix(quat.to_matrix(q)), q), 0.0, atol=1e-7
        )


def test_yaw_round_trip():
    yaw = np.linspace(-3.1, 3.1, 13)
    q = quat.from_yaw(yaw)
    np.testing.assert_allclose(quat.to_yaw(q), yaw, atol=1e-12)
    np.testing.assert_allclose(quat.to_yaw(-q), yaw, atol=1e-12)
    np.testing.assert_allclose(q[:, 1:3], 0.0)


def test_every_function_batches_over_leading_axes(rng):
    a = quat.normalize(rng.normal(size=(2, 3, 4)))
    b = quat.normalize(rng.normal(size=(2, 3, 4)))
    v = rng.normal(size=(2, 3, 3))
    t = rng.uniform(-1.0, 1.0, size=(2, 3))
    R = quat.to_matrix(a)
    batched = {
        "multiply": quat.multiply(a, b),
        "conjugate": quat.conjugate(a),
        "log": quat.log(a),
        "exp": quat.exp(v),
        "power": quat.power(a, t),
        "rotate": quat.rotate(a, v),
        "distance": quat.distance(a, b),
        "angle": quat.angle(a, b),
        "to_matrix": R,
        "from_matrix": quat.from_matrix(R),
    }
    for i in range(2):
        for j in range(3):
            single = {
                "multiply": quat.multiply(a[i, j], b[i, j]),
                "conjugate": quat.conjugate(a[i, j]),
                "log": quat.log(a[i, j]),
                "exp": quat.exp(v[i, j]),
                "power": quat.power(a[i, j], t[i, j]),
                "rotate": quat.rotate(a[i, j], v[i, j]),
                "distance": quat.distance(a[i, j], b[i, j]),
                "angle": quat.angle(a[i, j], b[i, j]),
                "to_matrix": quat.to_matrix(a[i, j]),
                "from_matrix": quat.from_matrix(R[i, j]),
            }
            for name, value in single.items():
                assert batched[name][i, j].shape == np.shape(value), name
                np.testing.assert_allclose(batched[name][i, j], value, atol=1e-12, err_msg=name)


def test_cross_is_numpys_cross_in_the_same_floats():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(500, 3)), rng.normal(size=(500, 3))
    np.testing.assert_array_equal(quat.cross(a, b), np.cross(a, b))
    np.testing.assert_array_equal(quat.cross(a[0], b), np.cross(a[0], b))  # broadcast
    np.testing.assert_array_equal(quat.cross(a[0], b[0]), np.cross(a[0], b[0]))


def test_exp_takes_the_series_only_where_the_vector_is_tiny():
    # A batch that mixes tiny and ordinary vectors gives each row what it gives alone.
    r = np.array([[1e-14, 0.0, 0.0], [0.3, -0.2, 0.1], [0.0, 0.0, 0.0]])
    rows = np.array([quat.exp(x) for x in r])
    np.testing.assert_array_equal(quat.exp(r), rows)
    np.testing.assert_array_equal(rows[2], [1.0, 0.0, 0.0, 0.0])
    n = np.linalg.norm(r[1:2], axis=-1)[0]  # as exp computes it
    np.testing.assert_array_equal(rows[1], np.r_[np.cos(n), r[1] * (np.sin(n) / n)])
