"""projection: the vectorised camera model equals cv2.projectPoints; analytic Jacobians vs finite differences;
the pixels-only path gives the same numbers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from exocal.estimation.uncertainty import numeric_jacobian
from exocal.geometry.projection import (
    INTRINSIC_NAMES,
    K_dist_from_vector,
    intrinsics_vector,
    project_camera_points,
    project_uv,
)

CV_MATCH_TOL_PX = 1e-9  # same formula as OpenCV: only float rounding differs
FD_EPS = 1e-6  # central-difference step (parameter units)
FD_REL_TOL = 1e-6  # analytic vs finite-difference, relative to the largest entry of the block
FD_ABS_TOL = 1e-6  # floor: rounding of ~1e3 px values over a 2e-6 step is ~1e-7
N_POINTS = 200


def _random_case(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) camera-frame points [m] inside a ~70 deg field of view, and a (9,) intrinsics vector."""
    z = rng.uniform(0.3, 2.0, N_POINTS)
    xy = rng.uniform(-0.6, 0.6, (N_POINTS, 2)) * z[:, None]
    P = np.column_stack([xy, z])
    intr = np.array(
        [
            rng.uniform(500, 2000),
            rng.uniform(500, 2000),
            rng.uniform(300, 1000),
            rng.uniform(200, 600),
            rng.uniform(-0.3, 0.3),
            rng.uniform(-0.1, 0.1),
            rng.uniform(-0.01, 0.01),
            rng.uniform(-0.01, 0.01),
            rng.uniform(-0.05, 0.05),
        ]
    )
    return P, intr


@pytest.mark.parametrize("seed", range(5))
def test_equals_cv2_project_points(seed: int) -> None:
    P, intr = _random_case(np.random.default_rng(seed))
    K, dist = K_dist_from_vector(intr)
    ref, _ = cv2.projectPoints(P.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, dist)
    uv = project_camera_points(P, intr).uv_px
    assert uv.shape == (N_POINTS, 2)
    assert np.max(np.abs(uv - ref.reshape(-1, 2))) < CV_MATCH_TOL_PX


def test_intrinsics_vector_round_trip_and_short_dist() -> None:
    K = np.array([[1400.0, 0, 955.0], [0, 1402.0, 545.0], [0, 0, 1]])
    v = intrinsics_vector(K, [0.1, -0.2, 0.001, 0.002])  # 4 coefficients: k3 = 0
    assert v.shape == (len(INTRINSIC_NAMES),)
    np.testing.assert_array_equal(v, [1400.0, 1402.0, 955.0, 545.0, 0.1, -0.2, 0.001, 0.002, 0.0])
    K2, d2 = K_dist_from_vector(v)
    np.testing.assert_array_equal(K2, K)
    np.testing.assert_array_equal(d2, [0.1, -0.2, 0.001, 0.002, 0.0])


@pytest.mark.parametrize("seed", range(3))
def test_jacobians_match_finite_differences(seed: int) -> None:
    P, intr = _random_case(np.random.default_rng(100 + seed))
    P = P[:20]
    proj = project_camera_points(P, intr)
    for n in range(len(P)):
        J_P = numeric_jacobian(lambda p, n=n: project_camera_points(p, intr).uv_px[0], P[n], FD_EPS)
        J_i = numeric_jacobian(lambda q, n=n: project_camera_points(P[n], q).uv_px[0], intr, FD_EPS)
        np.testing.assert_allclose(proj.d_uv_d_P[n], J_P, rtol=0, atol=FD_REL_TOL * np.abs(J_P).max() + FD_ABS_TOL)
        for k in range(9):  # per column: fx (~x) and k3 (~x r^6) live on very different scales
            col = J_i[:, k]
            atol = FD_REL_TOL * np.abs(col).max() + FD_ABS_TOL
            np.testing.assert_allclose(proj.d_uv_d_intr[n][:, k], col, rtol=0, atol=atol, err_msg=INTRINSIC_NAMES[k])


@pytest.mark.parametrize("seed", range(3))
def test_pixels_alone_and_without_the_intrinsics_jacobian_are_the_same_numbers(seed: int) -> None:
    P, intr = _random_case(np.random.default_rng(200 + seed))
    full = project_camera_points(P, intr)
    lean = project_camera_points(P, intr, intrinsics_jacobian=False)
    np.testing.assert_array_equal(project_uv(P, intr), full.uv_px)  # the same arithmetic: bit for bit
    np.testing.assert_array_equal(lean.uv_px, full.uv_px)
    np.testing.assert_array_equal(lean.d_uv_d_P, full.d_uv_d_P)
    assert lean.d_uv_d_intr.shape == (N_POINTS, 2, 0)
