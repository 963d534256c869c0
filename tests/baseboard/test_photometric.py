"""Photometric board pose on homography-rendered boards with known truth (blur, start, distortion, Jacobian)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from synth import K_TRUE, board_image_in_camera

from exocal import boards
from exocal.baseboard.mean_image import Patch, crop_patch
from exocal.baseboard.photometric import PhotometricModel, fit_board_pose
from exocal.geometry import conventions, se3
from exocal.vision.detect import detect_boards, to_gray
from exocal.vision.pnp import solve_pnp

SPEC = boards.load_board("coarse-3x3-arm1")
T_BOARD_IN_CAM = se3.make_T(se3.rpy_to_R([np.pi - 0.55, 0.05, 0.2]), [0.05, -0.02, 1.2])
BLACK_DN = 20.0
LENS_BLUR_PX = 0.6
#: Camera position error [mm] of the photometric pose on a noise-free render through a 0.6 px lens (measured
#: 0.006 mm; edge-fit corners + PnP: 0.43 mm, biased by the neighbouring edges).
PHOTOMETRIC_CAM_TOL_MM = 0.03
#: The same with a lens (0.4 px) and a pixel-level spread after the pixels ([0.2, 0.6, 0.2], like demosaicing):
#: measured 0.029 mm (edge corners 0.87 mm).
MIXED_BLUR_CAM_TOL_MM = 0.1
#: The same with lens distortion, the distorted image made by resampling the ideal one (measured 0.07 mm, edge
#: corners 0.44 mm; the resampling itself is not quite the model's blur). Ignoring the distortion: 74 mm.
DISTORTED_CAM_TOL_MM = 0.2
BLUR_TOL_PX = 0.05
#: Largest relative error of an analytic Jacobian column against central differences (measured 1.7-5 % for the
#: pose, the image motion being taken at pixel centres; the blur columns are finite differences themselves).
JACOBIAN_REL_TOL = 0.1


def render(
    T_board_in_cam: np.ndarray = T_BOARD_IN_CAM, lens_blur_px: float = LENS_BLUR_PX, spread: float = 0.0
) -> np.ndarray:
    """The board through a Gaussian lens (before the pixels integrate) and a 3-tap pixel-level spread (after)."""
    img = board_image_in_camera(SPEC, T_board_in_cam, K_TRUE, lens_blur_px=lens_blur_px).astype(np.float32)
    if spread > 0:
        k = np.array([spread, 1.0 - 2.0 * spread, spread], dtype=np.float32)
        img = cv2.sepFilter2D(img, -1, k, k, borderType=cv2.BORDER_REPLICATE)
    return np.clip(np.rint(BLACK_DN + img * (1.0 - BLACK_DN / 255.0)), 0, 255).astype(np.uint8)


def cam_err_mm(T_board_in_cam: np.ndarray) -> float:
    return se3.pose_error(se3.invert(T_board_in_cam), se3.invert(T_BOARD_IN_CAM))[0]


def edge_start(img: np.ndarray, dist: np.ndarray | None = None) -> tuple[np.ndarray, Patch]:
    obs = detect_boards(img, {"b": SPEC})["b"]
    d = np.zeros(5) if dist is None else dist
    res = solve_pnp(obs.object_points_m, obs.image_points_px, K_TRUE, d)
    return res.T_board_in_cam, crop_patch(to_gray(img), obs.image_points_px, SPEC)


@pytest.fixture(scope="module")
def blurred() -> tuple[np.ndarray, Patch]:
    return edge_start(render())


@pytest.mark.slow
def test_recovers_pose_and_blur_where_edge_corners_are_biased(blurred: tuple[np.ndarray, Patch]) -> None:
    T0, patch = blurred
    fit = fit_board_pose(patch.gray, patch.origin_px, T0, K_TRUE, np.zeros(5), SPEC)
    assert fit.converged
    assert cam_err_mm(fit.T_board_in_cam) < PHOTOMETRIC_CAM_TOL_MM
    assert cam_err_mm(fit.T_board_in_cam) < 0.25 * cam_err_mm(T0)
    assert fit.lens_blur_px == pytest.approx(LENS_BLUR_PX, abs=BLUR_TOL_PX) and fit.pixel_spread < 0.02
    assert fit.rms_dn < 3.0 and fit.n_pixels > 5000
    assert np.all(np.isfinite(fit.cov6)) and np.all(np.linalg.eigvalsh(fit.cov6) > 0)


@pytest.mark.slow
def test_lens_and_pixel_level_blur_are_told_apart() -> None:
    T0, patch = edge_start(render(lens_blur_px=0.4, spread=0.2))
    fit = fit_board_pose(patch.gray, patch.origin_px, T0, K_TRUE, np.zeros(5), SPEC)
    assert fit.converged and cam_err_mm(fit.T_board_in_cam) < MIXED_BLUR_CAM_TOL_MM
    assert fit.lens_blur_px == pytest.approx(0.4, abs=BLUR_TOL_PX) and fit.pixel_spread == pytest.approx(0.2, abs=0.02)
    assert fit.blur_px == pytest.approx(np.sqrt(0.4**2 + 2 * 0.2), abs=BLUR_TOL_PX)


@pytest.mark.slow
def test_a_fit_that_cannot_start_is_not_converged(blurred: tuple[np.ndarray, Patch]) -> None:
    T0, patch = blurred
    fit = fit_board_pose(patch.gray, patch.origin_px, T0, K_TRUE, np.zeros(5), SPEC, max_iterations=0)
    assert not fit.converged and fit.iterations == 0
    np.testing.assert_array_equal(fit.T_board_in_cam, T0)


@pytest.mark.slow
def test_converges_from_a_start_a_pixel_off(blurred: tuple[np.ndarray, Patch]) -> None:
    T0, patch = blurred
    off = T0 @ se3.make_T(se3.rotvec_to_R([0.004, -0.003, 0.002]), [0.0005, -0.0004, 0.002])
    fit = fit_board_pose(patch.gray, patch.origin_px, off, K_TRUE, np.zeros(5), SPEC, blur0_px=1.0)
    assert fit.converged and cam_err_mm(fit.T_board_in_cam) < PHOTOMETRIC_CAM_TOL_MM


@pytest.mark.slow
def test_pose_jacobian_matches_finite_differences(blurred: tuple[np.ndarray, Patch]) -> None:
    _, patch = blurred
    problem = PhotometricModel(patch.gray.astype(float), patch.origin_px, T_BOARD_IN_CAM, K_TRUE, np.zeros(5), SPEC)
    blur = np.array([LENS_BLUR_PX**2, 0.05])  # [lens variance px^2, pixel spread]
    ev = problem.evaluate(T_BOARD_IN_CAM, blur)
    J = problem.jacobian(T_BOARD_IN_CAM, blur, ev)

    def predicted(x: np.ndarray) -> np.ndarray:  # the model at fixed gain/offset; x: [rot, pos, blur]
        T = se3.make_T(T_BOARD_IN_CAM[:3, :3] @ se3.rotvec_to_R(x[:3]), T_BOARD_IN_CAM[:3, 3] + x[3:6])
        m = problem.evaluate(T, blur + x[6:]).model[problem.mask]
        return problem.design(m) @ ev.coef

    # steps large enough that cv2.remap's 1/32-texel position rounding does not dominate the differences
    steps = [1e-3] * 3 + [3e-5] * 3 + [1e-3, 1e-3]
    for k, h in enumerate(steps):
        dx = np.zeros(8)
        dx[k] = h
        numeric = (predicted(dx) - predicted(-dx)) / (2 * h)
        # the gain/offset are re-solved in every evaluation: J is projected off their columns
        numeric -= ev.design @ np.linalg.lstsq(ev.design, numeric, rcond=None)[0]
        assert np.linalg.norm(J[:, k] - numeric) < JACOBIAN_REL_TOL * np.linalg.norm(numeric), k


@pytest.mark.slow
def test_lens_distortion_is_modelled() -> None:
    # off-centre (~0.34 of the focal length) where k1 moves the board by several px
    T_off = se3.make_T(T_BOARD_IN_CAM[:3, :3], [0.35, 0.2, 1.2])
    dist = np.array([-0.12, 0.05, 0.0005, -0.0003, 0.0])
    ideal = render(T_off).astype(np.float32)
    # distorted image: each pixel shows the ideal image at its undistorted position (around the board only)
    corners = boards.geometry(SPEC).all_corners
    px, _ = cv2.projectPoints(corners, *conventions.T_to_rvec_tvec(T_off), K_TRUE, dist)
    lo, hi = px.reshape(-1, 2).min(axis=0) - 40, px.reshape(-1, 2).max(axis=0) + 40
    xs, ys = np.meshgrid(np.arange(int(lo[0]), int(hi[0]), dtype=float), np.arange(int(lo[1]), int(hi[1]), dtype=float))
    und = cv2.undistortPoints(np.stack([xs, ys], -1).reshape(-1, 1, 2), K_TRUE, dist, P=K_TRUE).reshape(*xs.shape, 2)
    img = np.full_like(ideal, 110.0)
    img[int(lo[1]) : int(hi[1]), int(lo[0]) : int(hi[0])] = cv2.remap(
        ideal, und[..., 0].astype(np.float32), und[..., 1].astype(np.float32), cv2.INTER_LINEAR
    )
    img8 = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    T0, patch = edge_start(img8, dist)
    fit = fit_board_pose(patch.gray, patch.origin_px, T0, K_TRUE, dist, SPEC)
    ignored = fit_board_pose(patch.gray, patch.origin_px, T0, K_TRUE, np.zeros(5), SPEC)
    err = se3.pose_error(se3.invert(fit.T_board_in_cam), se3.invert(T_off))[0]
    err_ignored = se3.pose_error(se3.invert(ignored.T_board_in_cam), se3.invert(T_off))[0]
    err_edge = se3.pose_error(se3.invert(T0), se3.invert(T_off))[0]
    assert fit.converged and err < DISTORTED_CAM_TOL_MM and err < 0.5 * err_edge
    assert err_ignored > 3 * err


def test_fit_reports_its_costs_and_an_iteration_cap(blurred: tuple[np.ndarray, Patch]) -> None:
    T0, patch = blurred
    fit = fit_board_pose(patch.gray, patch.origin_px, T0, K_TRUE, np.zeros(5), SPEC)
    assert fit.converged and fit.final_cost_per_obs < fit.initial_cost_per_obs
    assert fit.final_cost_per_obs == pytest.approx(0.5 * fit.rms_dn**2, rel=1e-9)
    capped = fit_board_pose(patch.gray, patch.origin_px, T0, K_TRUE, np.zeros(5), SPEC, max_iterations=1)
    assert not capped.converged and capped.iterations == 1
    assert fit.final_cost_per_obs <= capped.final_cost_per_obs < capped.initial_cost_per_obs
