"""numpy rotation conversions agree with scipy's Rotation over seeded random and edge-case rotations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from exocal.geometry import rotations

TOL = 1e-12  # float64 round-off of a few operations
N = 500


@pytest.fixture(scope="module")
def rotvecs() -> np.ndarray:
    """(N + 7, 3) [rad]: random axes at angles over [0, pi], plus the identity, tiny and near-pi angles."""
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(N, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    v = axes * rng.uniform(0.0, np.pi, size=(N, 1))
    edge = np.array([[0.0, 0, 0], [1e-9, 0, 0], [0, 3e-6, -2e-6], [np.pi - 1e-7, 0, 0], [0, 0, np.pi - 1e-3]])
    return np.vstack([v, edge, [[1e-5, 2e-5, 0]], [[0.3, -0.2, 0.1]]])


def test_rotvec_to_matrix_matches_scipy_batched_and_single(rotvecs: np.ndarray) -> None:
    want = Rotation.from_rotvec(rotvecs).as_matrix()
    np.testing.assert_allclose(rotations.rotvec_to_matrix(rotvecs), want, atol=TOL)
    np.testing.assert_allclose(rotations.rotvec_to_matrix(rotvecs[3]), want[3], atol=TOL)


def test_single_rotation_paths_equal_the_batched_ones(rotvecs: np.ndarray) -> None:
    """The scalar fast paths (one rotation) give the batched results to round-off."""
    R = rotations.rotvec_to_matrix(rotvecs)
    for v, M in zip(rotvecs, R, strict=True):
        np.testing.assert_allclose(rotations.rotvec_to_matrix(v), M, atol=TOL)
        np.testing.assert_allclose(
            rotations.matrix_to_quat_xyzw(M), rotations.matrix_to_quat_xyzw(M[None])[0], atol=TOL
        )
        np.testing.assert_allclose(rotations.matrix_to_rotvec(M), rotations.matrix_to_rotvec(M[None])[0], atol=TOL)


def test_matrix_to_rotvec_inverts_and_matches_scipy(rotvecs: np.ndarray) -> None:
    R = Rotation.from_rotvec(rotvecs).as_matrix()
    got = rotations.matrix_to_rotvec(R)
    np.testing.assert_allclose(got, Rotation.from_matrix(R).as_rotvec(), atol=1e-9)  # near pi: conditioning
    np.testing.assert_allclose(got[:N], rotvecs[:N], atol=1e-9)
    np.testing.assert_allclose(rotations.rotvec_to_matrix(got), R, atol=TOL)
    assert np.all(np.linalg.norm(got, axis=1) <= np.pi + 1e-12)
    np.testing.assert_array_equal(rotations.matrix_to_rotvec(np.eye(3)), np.zeros(3))


def test_quaternions_match_scipy_with_w_non_negative(rotvecs: np.ndarray) -> None:
    R = Rotation.from_rotvec(rotvecs).as_matrix()
    q = rotations.matrix_to_quat_xyzw(R)
    want = Rotation.from_matrix(R).as_quat()
    want *= np.where(want[:, 3:] < 0, -1.0, 1.0)
    np.testing.assert_allclose(q, want, atol=1e-9)
    assert np.all(q[:, 3] >= 0) and np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=TOL)
    np.testing.assert_allclose(rotations.quat_xyzw_to_matrix(q), R, atol=TOL)
    np.testing.assert_allclose(rotations.quat_xyzw_to_matrix(2.0 * q[0]), R[0], atol=TOL)  # normalised first


def test_rpy_matches_scipy_extrinsic_xyz(rotvecs: np.ndarray) -> None:
    for v in rotvecs[:100]:
        R = Rotation.from_rotvec(v).as_matrix()
        rpy = rotations.matrix_to_rpy(R)
        np.testing.assert_allclose(rpy, Rotation.from_matrix(R).as_euler("xyz"), atol=1e-9)
        np.testing.assert_allclose(rotations.rpy_to_matrix(rpy), R, atol=TOL)


def test_rpy_at_gimbal_lock_still_rebuilds_the_rotation() -> None:
    R = Rotation.from_euler("xyz", [0.4, np.pi / 2, -0.3]).as_matrix()
    rpy = rotations.matrix_to_rpy(R)
    assert rpy[0] == 0.0 and rpy[1] == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(rotations.rpy_to_matrix(rpy), R, atol=1e-9)


def test_weighted_mean_matches_scipy() -> None:
    rng = np.random.default_rng(3)
    base = Rotation.from_rotvec([0.3, -1.0, 2.0])
    spread = Rotation.from_rotvec(rng.normal(scale=0.2, size=(40, 3)))
    Rs = (base * spread).as_matrix()
    w = rng.uniform(0.1, 2.0, size=40)
    np.testing.assert_allclose(
        rotations.mean_matrix(Rs, w), Rotation.from_matrix(Rs).mean(weights=w).as_matrix(), atol=1e-10
    )
    np.testing.assert_allclose(rotations.mean_matrix(Rs[:1]), Rs[0], atol=TOL)
