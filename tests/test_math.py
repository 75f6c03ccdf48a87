"""Quaternion maths against scipy (scipy uses (x, y, z, w); MuJoCo and we use (w, x, y, z))."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mjx_dex import math as qmath


def to_scipy(q):
    q = np.asarray(q)
    return Rotation.from_quat(np.concatenate([q[..., 1:], q[..., :1]], axis=-1))


def from_scipy(rotation):
    xyzw = rotation.as_quat()
    return np.concatenate([xyzw[..., 3:], xyzw[..., :3]], axis=-1)


@pytest.fixture
def quats():
    return from_scipy(Rotation.random(64, random_state=0)), from_scipy(Rotation.random(64, random_state=1))


def test_quat_mul_composes_rotations_like_scipy(quats):
    a, b = quats
    expected = to_scipy(a) * to_scipy(b)
    np.testing.assert_allclose(to_scipy(qmath.quat_mul(a, b)).as_matrix(), expected.as_matrix(), atol=1e-5)


def test_quat_rotate_and_matrix_match_scipy(quats):
    a, _ = quats
    vectors = np.random.default_rng(0).normal(size=(64, 3))
    np.testing.assert_allclose(qmath.quat_rotate(a, vectors), to_scipy(a).apply(vectors), atol=1e-5)
    np.testing.assert_allclose(qmath.quat_to_matrix(a), to_scipy(a).as_matrix(), atol=1e-5)


def test_conjugate_is_inverse(quats):
    a, _ = quats
    identity = qmath.quat_mul(a, qmath.quat_conjugate(a))
    np.testing.assert_allclose(np.abs(identity[:, 0]), 1.0, atol=1e-6)


def test_axis_angle_matches_scipy_rotvec():
    axes = np.random.default_rng(2).normal(size=(32, 3))
    angles = np.random.default_rng(3).uniform(-np.pi, np.pi, size=32)
    q = qmath.quat_from_axis_angle(axes, angles)
    unit = axes / np.linalg.norm(axes, axis=-1, keepdims=True)
    expected = Rotation.from_rotvec(unit * angles[:, None])
    np.testing.assert_allclose(to_scipy(q).as_matrix(), expected.as_matrix(), atol=1e-5)


def test_orientation_error_is_scipy_geodesic_angle(quats):
    a, b = quats
    expected = (to_scipy(a).inv() * to_scipy(b)).magnitude()
    np.testing.assert_allclose(qmath.orientation_error_rad(a, b), expected, atol=1e-4)
    # q and -q are the same orientation
    np.testing.assert_allclose(qmath.orientation_error_rad(a, -a), 0.0, atol=1e-3)


def test_quaternion_distance_squared_known_values():
    identity = jnp.array([1.0, 0.0, 0.0, 0.0])
    half_turn = qmath.quat_from_axis_angle(jnp.array([0.0, 0.0, 1.0]), jnp.pi)
    quarter = qmath.quat_from_axis_angle(jnp.array([1.0, 0.0, 0.0]), jnp.pi / 2)
    assert float(qmath.quaternion_distance_squared(identity, identity)) == pytest.approx(0.0, abs=1e-6)
    assert float(qmath.quaternion_distance_squared(identity, -identity)) == pytest.approx(0.0, abs=1e-6)
    assert float(qmath.quaternion_distance_squared(identity, half_turn)) == pytest.approx(2.0, abs=1e-6)
    assert float(qmath.quaternion_distance_squared(identity, quarter)) == pytest.approx(2 - 2 * np.cos(np.pi / 4), abs=1e-6)


def test_random_quat_is_unit_and_uniform():
    q = np.asarray(qmath.random_quat(jax.random.PRNGKey(0), (20000,)))
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-5)
    # For uniform rotations the angle has density (1 - cos t) / pi on [0, pi]: mean pi/2 + 2/pi.
    angles = np.asarray(qmath.rotation_angle_rad(q))
    assert angles.mean() == pytest.approx(np.pi / 2 + 2 / np.pi, abs=0.02)


def test_cube_rotations_are_the_24_axis_aligned_orientations():
    matrices = np.asarray(qmath.quat_to_matrix(qmath.cube_rotation_quats()))
    assert matrices.shape == (24, 3, 3)
    np.testing.assert_allclose(np.abs(matrices).sum(axis=-1), 1.0, atol=1e-5)  # signed permutations
    np.testing.assert_allclose(np.linalg.det(matrices), 1.0, atol=1e-5)
    assert len({tuple(np.round(m, 3).ravel()) for m in matrices}) == 24


def test_quat_from_matrix_matches_scipy_including_half_turns(quats):
    a, _ = quats
    half_turns = from_scipy(Rotation.from_rotvec(np.pi * np.eye(3)))  # trace -1: the w-branch is unusable
    rotations = np.concatenate([a, half_turns, [[1.0, 0, 0, 0]]]).astype(np.float32)
    ours = np.asarray(qmath.quat_from_matrix(jnp.asarray(to_scipy(rotations).as_matrix(), jnp.float32)))
    expected = from_scipy(to_scipy(rotations))
    expected = np.where(expected[:, :1] < 0, -expected, expected)
    np.testing.assert_allclose(np.abs(np.sum(ours * expected, axis=-1)), 1.0, atol=1e-5)
    np.testing.assert_allclose(to_scipy(ours).as_matrix(), to_scipy(rotations).as_matrix(), atol=1e-5)
    assert np.all(ours[:, 0] >= 0)
