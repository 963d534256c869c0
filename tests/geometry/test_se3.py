"""se3: round trips over seeded random poses, and the T_a_in_b composition rule."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from exocal.geometry import se3

SEED = 20261212
N = 50
TOL = 1e-10  # round trips of float64 math
ANGLE_TOL_RAD = 1e-9


@pytest.fixture
def poses() -> list[np.ndarray]:
    rng = np.random.default_rng(SEED)
    return [se3.random_pose(rng, max_translation_m=2.0) for _ in range(N)]


def test_random_pose_is_rigid_and_in_the_cube(poses: list[np.ndarray]) -> None:
    for T in poses:
        assert se3.is_rigid(T, tol=1e-12)
        assert np.all(np.abs(T[:3, 3]) <= 2.0)
    # seeded: the same generator seed gives the same poses, another seed does not
    again = se3.random_pose(np.random.default_rng(SEED), max_translation_m=2.0)
    np.testing.assert_array_equal(again, poses[0])
    assert not np.allclose(se3.random_pose(np.random.default_rng(SEED + 1), 2.0), poses[0])


def test_invert_and_compose(poses: list[np.ndarray]) -> None:
    for T_a_in_b, T_b_in_c in itertools.pairwise(poses):
        np.testing.assert_allclose(se3.compose(T_a_in_b, se3.invert(T_a_in_b)), np.eye(4), atol=TOL)
        np.testing.assert_allclose(se3.invert(T_a_in_b), np.linalg.inv(T_a_in_b), atol=TOL)
        T_a_in_c = se3.compose(T_b_in_c, T_a_in_b)
        p_a = np.array([[0.1, -0.2, 0.3], [1.0, 2.0, -3.0]])
        # p_c = T_b_in_c @ (T_a_in_b @ p_a)
        np.testing.assert_allclose(
            se3.transform_points(T_a_in_c, p_a),
            se3.transform_points(T_b_in_c, se3.transform_points(T_a_in_b, p_a)),
            atol=TOL,
        )
        np.testing.assert_allclose(
            se3.invert(T_a_in_c), se3.compose(se3.invert(T_a_in_b), se3.invert(T_b_in_c)), atol=TOL
        )
    np.testing.assert_array_equal(se3.compose(), np.eye(4))


def test_transform_points_matches_homogeneous_product(poses: list[np.ndarray]) -> None:
    rng = np.random.default_rng(SEED)
    p = rng.normal(size=(7, 3))
    for T in poses[:5]:
        ph = np.c_[p, np.ones(len(p))] @ T.T
        np.testing.assert_allclose(se3.transform_points(T, p), ph[:, :3], atol=TOL)
    assert se3.transform_points(np.eye(4), [1.0, 2.0, 3.0]).shape == (1, 3)


def test_is_rigid_rejects_non_rigid() -> None:
    T = se3.make_T(np.eye(3), [1, 2, 3])
    assert se3.is_rigid(T)
    assert not se3.is_rigid(se3.make_T(np.diag([1.0, 1.0, -1.0]), [0, 0, 0]))  # reflection
    assert not se3.is_rigid(se3.make_T(np.eye(3) * 1.01, [0, 0, 0]))  # scale
    bad_row = T.copy()
    bad_row[3, 0] = 0.5
    assert not se3.is_rigid(bad_row)
    nan = T.copy()
    nan[0, 3] = np.nan
    assert not se3.is_rigid(nan)
    assert not se3.is_rigid(np.eye(3))


def test_rotvec_tvec_round_trip(poses: list[np.ndarray]) -> None:
    for T in poses:
        r, t = se3.T_to_rotvec_t(T)
        assert np.linalg.norm(r) <= np.pi + 1e-12
        np.testing.assert_allclose(se3.T_from_rotvec_t(r, t), T, atol=TOL)
    # a known one: 90 deg about z maps x to y
    R = se3.rotvec_to_R([0, 0, np.pi / 2])
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=TOL)


def test_quaternion_orders(poses: list[np.ndarray]) -> None:
    for T in poses:
        R = T[:3, :3]
        q_wxyz = se3.R_to_quat_wxyz(R)
        assert q_wxyz[0] >= 0  # canonical hemisphere
        assert np.linalg.norm(q_wxyz) == pytest.approx(1.0, abs=TOL)
        q_xyzw = Rotation.from_matrix(R).as_quat()  # scipy's order
        np.testing.assert_allclose(q_wxyz, np.sign(q_xyzw[3]) * q_xyzw[[3, 0, 1, 2]], atol=TOL)
        np.testing.assert_allclose(se3.quat_wxyz_to_R(q_wxyz), R, atol=TOL)
        np.testing.assert_allclose(se3.quat_wxyz_to_R(-q_wxyz), R, atol=TOL)  # q and -q are one rotation
    # 90 deg about x: w = cos 45, x = sin 45
    s = np.sqrt(0.5)
    np.testing.assert_allclose(se3.R_to_quat_wxyz(se3.rotvec_to_R([np.pi / 2, 0, 0])), [s, s, 0, 0], atol=TOL)


def _Rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _Ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _Rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_rpy_is_extrinsic_xyz(poses: list[np.ndarray]) -> None:
    rng = np.random.default_rng(SEED)
    for _ in range(N):
        rpy = rng.uniform([-np.pi, -np.pi / 2 + 0.01, -np.pi], [np.pi, np.pi / 2 - 0.01, np.pi])
        R = se3.rpy_to_R(rpy)
        np.testing.assert_allclose(R, _Rz(rpy[2]) @ _Ry(rpy[1]) @ _Rx(rpy[0]), atol=TOL)
        np.testing.assert_allclose(se3.R_to_rpy(R), rpy, atol=1e-9)
    for T in poses:
        np.testing.assert_allclose(se3.rpy_to_R(se3.R_to_rpy(T[:3, :3])), T[:3, :3], atol=TOL)


def test_exp6_log6_round_trip(poses: list[np.ndarray]) -> None:
    for T in poses:
        xi = se3.log6(T)
        assert xi.shape == (6,)
        np.testing.assert_allclose(xi[3:], T[:3, 3], atol=TOL)  # translation is decoupled
        np.testing.assert_allclose(se3.exp6(xi), T, atol=TOL)
    rng = np.random.default_rng(SEED)
    for _ in range(N):
        xi = np.r_[rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)]  # |rotvec| < pi: log6 inverts exactly
        np.testing.assert_allclose(se3.log6(se3.exp6(xi)), xi, atol=TOL)


def test_pose_error_known_offsets(poses: list[np.ndarray]) -> None:
    for T in poses:
        assert se3.pose_error(T, T) == pytest.approx((0.0, 0.0), abs=1e-5)
        offset = se3.make_T(se3.rotvec_to_R([0, 0, np.radians(3.0)]), [0.003, -0.004, 0.0])  # 5 mm, 3 deg
        T2 = T.copy()
        T2[:3, :3] = T[:3, :3] @ offset[:3, :3]
        T2[:3, 3] = T[:3, 3] + offset[:3, 3]
        pos_mm, rot_deg = se3.pose_error(T2, T)
        assert pos_mm == pytest.approx(5.0, abs=1e-9)
        assert rot_deg == pytest.approx(3.0, abs=1e-6)
        assert se3.pose_error(T, T2) == pytest.approx((pos_mm, rot_deg), abs=1e-9)


def test_rotation_angle_is_exact_for_tiny_angles() -> None:
    """arccos((tr - 1) / 2) has ~1e-8 rad of round-off near 0; the atan2 form keeps the digits."""
    for angle in (1e-12, 1e-9, 1e-6, 3e-3):
        assert se3.rotation_angle_rad(se3.rotvec_to_R([0.0, angle, 0.0])) == pytest.approx(angle, rel=1e-9)


def test_rotation_angle_range() -> None:
    assert se3.rotation_angle_rad(np.eye(3)) == 0.0
    assert se3.rotation_angle_rad(se3.rotvec_to_R([np.pi, 0, 0])) == pytest.approx(np.pi, abs=ANGLE_TOL_RAD)
    assert se3.rotation_angle_rad(se3.rotvec_to_R([0, 0.7, 0])) == pytest.approx(0.7, abs=ANGLE_TOL_RAD)


def test_mean_rotation_and_mean_pose() -> None:
    rng = np.random.default_rng(SEED)
    center = se3.random_pose(rng)
    # symmetric perturbations +d / -d about the centre average back to it exactly
    deltas = [se3.rotvec_to_R(rng.normal(scale=0.05, size=3)) for _ in range(10)]
    Rs = [center[:3, :3] @ d for d in deltas] + [center[:3, :3] @ d.T for d in deltas]
    R_mean = se3.mean_rotation(np.array(Rs))
    assert np.degrees(se3.rotation_angle_rad(R_mean.T @ center[:3, :3])) < 0.01
    # weights: all weight on one rotation returns it
    w = np.zeros(len(Rs))
    w[3] = 1.0
    np.testing.assert_allclose(se3.mean_rotation(np.array(Rs), w), Rs[3], atol=1e-9)
    Ts = np.array([se3.make_T(R, center[:3, 3] + rng.normal(scale=0.01, size=3)) for R in Rs])
    T_mean = se3.mean_pose(Ts)
    np.testing.assert_allclose(T_mean[:3, 3], Ts[:, :3, 3].mean(axis=0), atol=TOL)
    assert se3.is_rigid(T_mean)


def test_batched_exp6_log6_round_trip_and_agree_with_single(poses: list[np.ndarray]) -> None:
    T = np.stack(poses)
    xi = se3.log6(T)
    assert xi.shape == (N, 6)
    np.testing.assert_allclose(se3.exp6(xi), T, atol=TOL)
    for k in (0, 7, N - 1):
        np.testing.assert_allclose(xi[k], se3.log6(T[k]), atol=TOL)
        np.testing.assert_allclose(se3.exp6(xi[k]), T[k], atol=TOL)
    assert se3.exp6(xi[:1]).shape == (1, 4, 4) and se3.log6(T[:1]).shape == (1, 6)


def test_hat_is_the_cross_product() -> None:
    rng = np.random.default_rng(SEED)
    a, b = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", se3.hat(a), b), np.cross(a, b), atol=TOL)
    np.testing.assert_allclose(se3.hat(a[0]) @ b[0], np.cross(a[0], b[0]), atol=TOL)
    assert se3.hat(a[:3]).shape == (3, 3, 3)  # three vectors, not one matrix


#: Central differences at step 1e-6 agree with the analytic Jacobians to ~1e-9; this leaves a margin.
FD_STEP = 1e-6
FD_TOL = 1e-7


@pytest.mark.parametrize("angle_rad", [0.0, 1e-9, 0.3, 2.0, 3.1])
def test_so3_right_jacobian_matches_finite_differences(angle_rad: float) -> None:
    rng = np.random.default_rng(SEED)
    axis = rng.normal(size=3)
    w = angle_rad * axis / np.linalg.norm(axis)
    Jr = se3.so3_right_jacobian(w)
    R = se3.rotvec_to_R(w)
    numeric = np.zeros((3, 3))
    for k in range(3):
        d = np.zeros(3)
        d[k] = FD_STEP
        # Exp(w)^T Exp(w + d) = Exp(Jr d): the log of the left side, per unit step
        plus = se3.R_to_rotvec(R.T @ se3.rotvec_to_R(w + d))
        minus = se3.R_to_rotvec(R.T @ se3.rotvec_to_R(w - d))
        numeric[:, k] = (plus - minus) / (2 * FD_STEP)
    np.testing.assert_allclose(Jr, numeric, atol=FD_TOL)


def test_point_right_jacobian_matches_finite_differences(poses: list[np.ndarray]) -> None:
    rng = np.random.default_rng(SEED + 2)
    p = rng.normal(size=(4, 3))
    for T in poses[:5]:
        J = se3.point_right_jacobian(T[:3, :3], p)
        assert J.shape == (4, 3, 6)
        for k in range(6):
            d = np.zeros(6)
            d[k] = FD_STEP
            plus = se3.transform_points(T @ se3.exp6(d), p)
            minus = se3.transform_points(T @ se3.exp6(-d), p)
            np.testing.assert_allclose(J[:, :, k], (plus - minus) / (2 * FD_STEP), atol=FD_TOL)
    # one rotation per point (batched) gives the same as a shared one
    R = np.stack([poses[0][:3, :3]] * 4)
    np.testing.assert_allclose(se3.point_right_jacobian(R, p), se3.point_right_jacobian(poses[0][:3, :3], p), atol=TOL)


@pytest.mark.parametrize("theta", [0.0, 1e-9, 0.3, 1.5, 3.0])
def test_so3_right_jacobian_property(theta: float) -> None:
    rng = np.random.default_rng(int(theta * 100))
    axis = rng.normal(size=3)
    w = theta * axis / np.linalg.norm(axis)
    Jr = se3.so3_right_jacobian(w)
    for _ in range(5):
        d = rng.normal(size=3) * 1e-6
        lhs = se3.rotvec_to_R(w + d)
        rhs = se3.rotvec_to_R(w) @ se3.rotvec_to_R(Jr @ d)
        # first order exact: the remainder is O(|d|^2) ~ 1e-12
        assert np.abs(lhs - rhs).max() < 1e-10
        # and the identity is not trivially satisfied: without Jr the error is first order (unless w = 0)
        if theta > 0.1:
            assert np.abs(lhs - se3.rotvec_to_R(w) @ se3.rotvec_to_R(d)).max() > 1e-8
