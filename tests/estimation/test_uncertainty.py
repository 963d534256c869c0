"""uncertainty: numeric Jacobian, 1-sigma summaries, pose covariance propagation, residual variance."""

from __future__ import annotations

import numpy as np

from exocal.estimation.uncertainty import (
    numeric_jacobian,
    pose_tangent,
    propagate_pose,
    residual_sigma2,
    sigma_from_cov,
    static_error_covariance,
    unmodelled_pattern_covariance,
)
from exocal.geometry import se3

JAC_TOL = 1e-8  # central differences of smooth O(1) functions with eps 1e-6: error ~ eps^2
PROPAGATE_TOL = 1e-10  # linear maps propagate exactly (up to rounding)


def test_numeric_jacobian_of_known_function() -> None:
    def f(x: np.ndarray) -> np.ndarray:
        return np.array([np.sin(x[0]) * x[1], x[1] ** 2, np.exp(x[2]) + x[0]])

    x = np.array([0.3, -1.2, 0.5])
    J_true = np.array(
        [
            [np.cos(x[0]) * x[1], np.sin(x[0]), 0.0],
            [0.0, 2 * x[1], 0.0],
            [1.0, 0.0, np.exp(x[2])],
        ]
    )
    J = numeric_jacobian(f, x)
    assert J.shape == (3, 3)
    np.testing.assert_allclose(J, J_true, atol=JAC_TOL)


def test_sigma_from_cov_units_and_clipping() -> None:
    cov = np.diag([np.radians(0.1) ** 2, np.radians(0.2) ** 2, -1e-12, 0.001**2, 0.002**2, 0.0])
    s = sigma_from_cov(cov)
    np.testing.assert_allclose(s.rot_xyz_deg, [0.1, 0.2, 0.0], atol=1e-12)  # negative variance (rounding) -> 0
    np.testing.assert_allclose(s.pos_xyz_mm, [1.0, 2.0, 0.0], atol=1e-12)
    assert abs(s.pos_mm - np.sqrt(5.0)) < 1e-12
    assert abs(s.rot_deg - np.sqrt(0.05)) < 1e-12
    d = s.as_dict()
    assert set(d) == {"pos_mm", "rot_deg", "pos_xyz_mm", "rot_xyz_deg"}
    assert d["pos_xyz_mm"] == (1.0, 2.0, 0.0)


def test_pose_tangent_is_local_rotation_and_global_translation() -> None:
    rng = np.random.default_rng(0)
    T0 = se3.random_pose(rng, 0.5)
    w, v = np.array([0.01, -0.02, 0.03]), np.array([0.001, 0.002, -0.003])
    T = se3.make_T(T0[:3, :3] @ se3.rotvec_to_R(w), T0[:3, 3] + v)
    np.testing.assert_allclose(pose_tangent(T0, T), np.concatenate([w, v]), atol=1e-14)


def test_propagate_pose_linear_case_is_exact() -> None:
    rng = np.random.default_rng(1)
    R0, t0 = se3.random_pose(rng)[:3, :3], rng.normal(size=3)
    M = rng.normal(size=(3, 3))  # translation = t0 + M p[3:], rotation = R0 Exp(p[:3]): linear in the tangent
    p0 = np.zeros(6)
    L = rng.normal(size=(6, 6)) * 1e-3
    C = L @ L.T

    def T_of(p: np.ndarray) -> np.ndarray:
        return se3.make_T(R0 @ se3.rotvec_to_R(p[:3]), t0 + M @ p[3:])

    J = np.zeros((6, 6))
    J[:3, :3] = np.eye(3)
    J[3:, 3:] = M
    np.testing.assert_allclose(propagate_pose(T_of, p0, C), J @ C @ J.T, atol=PROPAGATE_TOL)


def test_residual_sigma2_is_unbiased_ssr_over_dof() -> None:
    r = np.arange(10.0).reshape(5, 2)
    assert residual_sigma2(r, 4) == float(np.sum(r**2) / (10 - 4))
    assert residual_sigma2(r, 20) == float(np.sum(r**2))  # dof clamped to 1: never divides by <= 0
    rng = np.random.default_rng(2)
    big = rng.normal(0, 0.3, 200_000)
    assert abs(residual_sigma2(big, 6) / 0.09 - 1.0) < 0.01  # 1 % for 2e5 samples (sd ~0.3 %)


def test_cr2_cluster_covariance_matches_the_explicit_formula() -> None:
    """CR2 (Bell & McCaffrey): residuals of cluster g corrected by (I - H_gg)^(-1/2), then the sandwich."""
    from exocal.estimation.uncertainty import cr2_cluster_covariance

    rng = np.random.default_rng(5)
    J = rng.normal(size=(40, 3))
    r = rng.normal(size=40)
    clusters = np.repeat(np.arange(10), 4)
    rng.shuffle(clusters)  # labels need not be sorted
    JtJ_inv = np.linalg.inv(J.T @ J)
    meat = np.zeros((3, 3))
    for g in range(10):
        idx = clusters == g
        H = J[idx] @ JtJ_inv @ J[idx].T
        w, V = np.linalg.eigh(np.eye(idx.sum()) - H)
        adj = V @ np.diag(1.0 / np.sqrt(w)) @ V.T @ r[idx]
        s = J[idx].T @ adj
        meat += np.outer(s, s)
    expected = JtJ_inv @ meat @ JtJ_inv
    np.testing.assert_allclose(cr2_cluster_covariance(J, r, clusters, JtJ_inv), expected, rtol=1e-9)


def test_static_error_covariance_matches_monte_carlo_and_does_not_shrink_with_repeats() -> None:
    """One error per label, repeated in every observation of it: the exact linear covariance, and
    repeating every observation k times leaves it unchanged (where independent noise would shrink by k)."""
    rng = np.random.default_rng(4)
    n_pts, P, sigma = 30, 4, 0.2
    labels = np.arange(n_pts) % 10  # 10 physical points, each seen 3 times
    J = rng.normal(size=(2 * n_pts, P))
    A = rng.normal(size=(n_pts, 2, 1))  # one scalar error per label, mapped into each observation
    B = np.linalg.inv(J.T @ J)
    dx = []
    for _ in range(4000):
        b = rng.normal(0, sigma, (10, 1))
        e = np.einsum("nik,nk->ni", A, b[labels]).reshape(-1)
        dx.append(B @ J.T @ e)
    mc = np.cov(np.array(dx).T)
    pred = static_error_covariance(J, labels, B, sigma, A)
    assert np.allclose(np.diag(mc), np.diag(pred), rtol=0.1)
    k = 5
    Jk, lk, Ak = np.tile(J, (k, 1)), np.tile(labels, k), np.tile(A, (k, 1, 1))
    rep = static_error_covariance(Jk, lk, np.linalg.inv(Jk.T @ Jk), sigma, Ak)
    assert np.allclose(rep, pred, rtol=1e-9, atol=1e-15)
    identity = static_error_covariance(J, labels, B, sigma)  # A = None: a 2-D error in the image
    assert identity.shape == (P, P) and np.all(np.linalg.eigvalsh(identity) > -1e-15)


PATTERN_SIZE = 0.3  # the injected static pattern's size (noise 1 per residual)
PATTERN_SIGMAS = 4.0  # a size estimate within this many of its reported sigmas
PATTERN_RATIO = (0.5, 2.0)  # RMS error of the fit that ignores the pattern / RMS reported sigma


def test_unmodelled_pattern_is_sized_from_residuals_and_covers_the_error_it_leaves() -> None:
    """A linear model fitted without a static pattern: the pattern's size is recovered from the
    residuals (within its reported sigma), the shift it causes stays the same as observations grow (so
    the covariance must not shrink), the returned covariance covers the solution's error, and a pattern
    the model absorbs entirely gets no size."""
    rng = np.random.default_rng(11)
    P, F, per = 3, 40, 6  # parameters, clusters (frames), residuals per cluster
    errs, sigmas = [], []
    for k in range(30):
        J = rng.normal(size=(F * per, P))
        a = rng.normal(size=(F * per, 1)) + 0.5 * J[:, :1]  # partly absorbable by the model
        clusters = np.repeat(np.arange(F), per)
        y = a[:, 0] * PATTERN_SIZE + rng.normal(size=F * per)
        JtJ_inv = np.linalg.inv(J.T @ J)
        beta = JtJ_inv @ J.T @ y  # truth: 0
        cov, theta, sd = unmodelled_pattern_covariance(J, J @ beta - y, a, clusters, JtJ_inv)
        assert abs(abs(theta[0]) - PATTERN_SIZE) < PATTERN_SIGMAS * sd[0], (k, theta, sd)
        errs.append(float(beta @ beta))
        sigmas.append(float(np.trace(cov + JtJ_inv)))
    ratio = np.sqrt(np.mean(errs) / np.mean(sigmas))
    assert PATTERN_RATIO[0] < ratio < PATTERN_RATIO[1], ratio
    # repeating every observation 4 times: the noise part would shrink by 2, the pattern's shift does not
    Jr, ar = np.tile(J, (4, 1)), np.tile(a, (4, 1))
    yr = np.tile(y, 4)
    JtJ_r = np.linalg.inv(Jr.T @ Jr)
    r_rep = Jr @ (JtJ_r @ Jr.T @ yr) - yr
    cov_r, theta_r, _ = unmodelled_pattern_covariance(Jr, r_rep, ar, np.arange(len(yr)) // per, JtJ_r)
    np.testing.assert_allclose(theta_r, theta, rtol=1e-9)
    G = JtJ_inv @ J.T @ a
    assert np.all(np.diag(cov_r) >= 0.99 * np.diag(G @ np.outer(theta, theta) @ G.T))
    absorbed, th0, _ = unmodelled_pattern_covariance(J, J @ beta - y, J[:, :1] * 2.0, clusters, JtJ_inv)
    np.testing.assert_array_equal(absorbed, 0.0)
    assert th0[0] == 0.0
