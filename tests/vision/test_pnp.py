"""pnp: planar pose recovery, the IPPE solution facing the camera, too few points, covariance vs Monte-Carlo."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import synth

from exocal import boards
from exocal.errors import SolveError
from exocal.estimation.uncertainty import pose_tangent
from exocal.geometry import se3
from exocal.vision import pnp

EXACT_POS_TOL_MM = 1e-6
EXACT_ROT_TOL_DEG = 1e-6
MC_SEEDS = 200
MC_NOISE_PX = 0.3
MC_RATIO = (0.7, 1.5)  # Monte-Carlo spread / predicted sigma


@pytest.fixture(scope="module")
def scene() -> synth.Scene:
    return synth.make_scene(np.random.default_rng(31), 4, "eye_to_hand")


def test_recovers_pose_noise_free(scene: synth.Scene) -> None:
    X = boards.geometry(scene.board).all_corners
    for T in scene.T_board_in_cam:
        uv = pnp.project(X, T, scene.K, scene.dist)
        r = pnp.solve_pnp(X, uv, scene.K, scene.dist)
        pos, rot = se3.pose_error(r.T_board_in_cam, T)
        assert pos < EXACT_POS_TOL_MM and rot < EXACT_ROT_TOL_DEG
        assert r.rms_px < 1e-6
        assert r.n_points == len(X)


def test_project_matches_cv2(scene: synth.Scene) -> None:
    X = boards.geometry(scene.board).all_corners
    T = scene.T_board_in_cam[0]
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    ref, _ = cv2.projectPoints(X, rvec, T[:3, 3], scene.K, scene.dist)
    np.testing.assert_allclose(pnp.project(X, T, scene.K, scene.dist), ref.reshape(-1, 2), atol=1e-9)


def _faces(T: np.ndarray) -> bool:
    """The board's +z (out of the print) points back along the viewing ray, towards the camera centre."""
    return bool(T[:3, 2] @ T[:3, 3] < 0)


def test_chosen_solution_faces_the_camera(scene: synth.Scene) -> None:
    rng = np.random.default_rng(2)
    X = boards.geometry(scene.board).all_corners
    for T in scene.T_board_in_cam:
        uv = pnp.project(X, T, scene.K, scene.dist) + rng.normal(0, 0.5, (len(X), 2))
        r = pnp.solve_pnp(X, uv, scene.K, scene.dist)
        assert _faces(r.T_board_in_cam)
        # both IPPE candidates, refined: the chosen one is the best of those facing the camera
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(X, uv, scene.K, scene.dist, flags=cv2.SOLVEPNP_IPPE)
        facing = []
        for rv, tv in zip(rvecs, tvecs, strict=True):
            rv, tv = cv2.solvePnPRefineLM(X, uv, scene.K, scene.dist, rv.copy(), tv.copy())
            Tc = se3.T_from_rotvec_t(rv.ravel(), tv.ravel())
            if _faces(Tc):
                facing.append(np.sqrt(np.mean(np.sum((uv - pnp.project(X, Tc, scene.K, scene.dist)) ** 2, 1))))
        assert r.rms_px == pytest.approx(min(facing), abs=1e-9)
        assert r.alt_rms_px is not None


@pytest.mark.parametrize("tilt_deg", [95.0, 100.0])
def test_off_axis_oblique_board_keeps_the_right_solution(tilt_deg: float) -> None:
    # 30 deg off the optical axis and turned away from it: the board still faces the camera centre
    # (viewing angle ~65 deg) although its +z has a positive camera-z component. Regression: choosing by
    # R[2, 2] < 0 picked the mirrored IPPE solution (12.7 px RMS, 128 deg off).
    spec = boards.load_board("even-larger-4x4")
    X = boards.geometry(spec).all_corners
    R = se3.rpy_to_R([0, np.radians(tilt_deg), 0]) @ se3.rpy_to_R([np.pi, 0, 0])
    T = se3.make_T(R, [0.35, 0.0, 0.6])
    assert T[2, 2] > 0 and _faces(T)
    uv = pnp.project(X, T, synth.K_TRUE, np.zeros(5))
    assert (uv[:, 0] > 0).all() and (uv[:, 0] < synth.SIZE[0]).all()
    r = pnp.solve_pnp(X, uv + np.random.default_rng(0).normal(0, 0.2, uv.shape), synth.K_TRUE, np.zeros(5))
    pos, rot = se3.pose_error(r.T_board_in_cam, T)
    assert pos < 0.1 and rot < 0.1  # [mm], [deg]
    assert r.rms_px < 0.4 and r.alt_rms_px is not None and r.alt_rms_px > 10 * r.rms_px


def test_too_few_points() -> None:
    X = np.zeros((3, 3))
    with pytest.raises(SolveError, match="PnP needs >= 4 matched points, got 3 object / 3 image"):
        pnp.solve_pnp(X, np.zeros((3, 2)), synth.K_TRUE, np.zeros(5))
    with pytest.raises(SolveError, match="got 8 object / 4 image"):
        pnp.solve_pnp(np.zeros((8, 3)), np.zeros((4, 2)), synth.K_TRUE, np.zeros(5))


def test_covariance_matches_monte_carlo(scene: synth.Scene) -> None:
    X = boards.geometry(scene.board).all_corners
    T = scene.T_board_in_cam[1]
    uv0 = pnp.project(X, T, scene.K, scene.dist)
    rng = np.random.default_rng(3)
    errs, covs = [], []
    for _ in range(MC_SEEDS):
        r = pnp.solve_pnp(X, uv0 + rng.normal(0, MC_NOISE_PX, uv0.shape), scene.K, scene.dist)
        errs.append(pose_tangent(T, r.T_board_in_cam))
        covs.append(r.cov6)
    e, cov = np.array(errs), np.mean(covs, axis=0)
    assert np.allclose(cov, cov.T, atol=1e-15)
    for part, sl in (("rotation", slice(0, 3)), ("position", slice(3, 6))):
        ratio = np.sqrt(np.mean(np.sum(e[:, sl] ** 2, 1))) / np.sqrt(np.trace(cov[sl, sl]))
        assert MC_RATIO[0] < ratio < MC_RATIO[1], f"{part}: Monte-Carlo / predicted = {ratio:.2f}"
    # per axis too (position along the ray is the weak direction)
    ratio_axes = np.std(e, axis=0) / np.sqrt(np.diag(cov))
    assert np.all((ratio_axes > MC_RATIO[0]) & (ratio_axes < MC_RATIO[1])), ratio_axes


#: Central differences of ~1e3 px projections at a 1e-7 step: rounding ~1e-5 px per unit; analytic ~exact.
PNP_JAC_FD_STEP = 1e-7
PNP_JAC_ATOL = 2e-3


def test_pnp_jacobian_matches_finite_differences(scene: synth.Scene) -> None:
    from exocal.geometry import conventions

    X = boards.geometry(scene.board).all_corners
    T = scene.T_board_in_cam[0]
    J = pnp.pnp_jacobian(T, X, scene.K, scene.dist)
    assert J.shape == (len(X), 2, 6)
    rvec, tvec = conventions.T_to_rvec_tvec(T)
    p0 = np.concatenate([rvec.ravel(), tvec.ravel()])
    for k in range(6):
        d = np.zeros(6)
        d[k] = PNP_JAC_FD_STEP
        plus = pnp.project(X, se3.T_from_rotvec_t((p0 + d)[:3], (p0 + d)[3:]), scene.K, scene.dist)
        minus = pnp.project(X, se3.T_from_rotvec_t((p0 - d)[:3], (p0 - d)[3:]), scene.K, scene.dist)
        np.testing.assert_allclose(J[:, :, k], (plus - minus) / (2 * PNP_JAC_FD_STEP), atol=PNP_JAC_ATOL)
