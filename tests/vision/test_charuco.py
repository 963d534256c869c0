"""ChArUco detection: chessboard corners on exact renders (saddle refinement vs OpenCV's), the board
frame and ids of the observation, a board that is not there, and the real ABB images."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from exocal import boards
from exocal.boards.render import BoardRenderer
from exocal.errors import ExocalError
from exocal.geometry import se3
from exocal.vision import detect, pnp, saddle

SIZE = (960, 720)
K = np.array([[900.0, 0.0, 480.5], [0.0, 900.0, 359.5], [0.0, 0.0, 1.0]])
T_BOARD_IN_CAM = se3.make_T(se3.rpy_to_R([np.pi - 0.45, 0.25, 0.3]), [0.01, -0.01, 0.5])
#: Median / max corner error [px] of the saddle fit on this exact render (measured 0.03 / 0.09;
#: OpenCV's corners 0.05 / 0.3, see docs/benchmarks.md).
SADDLE_MEDIAN_TOL_PX = 0.06
SADDLE_MAX_TOL_PX = 0.2
REALDATA = next(
    (
        p / "shared/realdata/industrial_calibration_charuco_abb"
        for p in Path(__file__).resolve().parents
        if (p / "shared/realdata/industrial_calibration_charuco_abb").is_dir()
    ),
    None,
)


def _render(spec_name: str, blur_px: float = 0.4, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    spec = boards.load_board(spec_name)
    img = 30.0 + 200.0 * BoardRenderer(spec, (0, 0), (SIZE[1], SIZE[0]), K, np.zeros(5)).render(T_BOARD_IN_CAM, blur_px)
    img += np.random.default_rng(seed).normal(0.0, 1.5, img.shape)
    truth = pnp.project(boards.geometry(spec).points, T_BOARD_IN_CAM, K, np.zeros(5))
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), truth


@pytest.mark.slow
@pytest.mark.parametrize("name", ["charuco-5x7-36mm", "charuco-a4-6x8-25mm"])
def test_saddle_corners_on_exact_render(name: str) -> None:
    img, truth = _render(name)
    spec = boards.load_board(name)
    obs, det = detect.detect_board(img, spec)
    assert obs.n_corners == len(truth) and obs.points_per_id == 1 and obs.n_markers == len(spec.ids)
    np.testing.assert_array_equal(obs.ids, np.arange(len(truth)))
    np.testing.assert_allclose(obs.object_points_m, boards.geometry(spec).points)
    err = np.linalg.norm(obs.image_points_px - truth[obs.ids], axis=1)
    assert np.median(err) < SADDLE_MEDIAN_TOL_PX and err.max() < SADDLE_MAX_TOL_PX
    ocv = detect.observe(det, spec, img, "opencv")
    err_cv = np.linalg.norm(ocv.image_points_px - truth[ocv.ids], axis=1)
    assert np.median(err) < np.median(err_cv)
    # PnP in the board frame recovers the pose
    res = pnp.solve_pnp(obs.object_points_m, obs.image_points_px, K, np.zeros(5), covariance=False)
    assert np.linalg.norm(res.T_board_in_cam[:3, 3] - T_BOARD_IN_CAM[:3, 3]) < 5e-4


def test_detect_boards_splits_charuco_and_grid_and_refuses_unknown_refinement() -> None:
    img, _ = _render("charuco-a4-6x8-25mm")
    specs = {"hand": boards.load_board("charuco-a4-6x8-25mm"), "base": boards.load_board("large-6x6")}
    obs = detect.detect_boards(img, specs)
    assert obs["hand"].n_corners == 35 and obs["base"].n_corners == 0
    # the chessboard corners' board-frame points are the board geometry's, bit for bit
    np.testing.assert_array_equal(
        obs["hand"].object_points_m, boards.geometry(specs["hand"]).object_points(obs["hand"].ids)
    )
    with pytest.raises(ExocalError, match=r"unknown ChArUco corner refinement 'x'.*saddle, opencv"):
        detect.detect_board(img, specs["hand"], charuco_refine="x")
    with pytest.raises(ExocalError, match="ChArUco board: its corners need the image"):
        detect.observe(detect.detect_markers(img, "DICT_6X6_250"), specs["hand"])


def test_blank_image_gives_an_empty_observation() -> None:
    obs, det = detect.detect_board(np.full((480, 640), 200, np.uint8), boards.load_board("charuco-5x7-36mm"))
    assert obs.n_corners == 0 and obs.n_markers == 0 and "no marker of board" in detect.describe_miss(det, obs.board)


def test_saddle_fit_converges_from_a_pixel_off_and_refuses_a_flat_patch() -> None:
    img, truth = _render("charuco-5x7-36mm", blur_px=0.8)
    start = truth + np.random.default_rng(1).uniform(-1.0, 1.0, truth.shape)
    out, ok = saddle.refine_saddles(img, start, 5.0)
    assert ok.all() and np.median(np.linalg.norm(out - truth, axis=1)) < SADDLE_MEDIAN_TOL_PX
    flat, ok_flat = saddle.refine_saddles(np.full((50, 50), 128, np.uint8), np.array([[25.0, 25.0]]), 5.0)
    assert not ok_flat.any() and np.allclose(flat, [[25.0, 25.0]])


@pytest.mark.skipif(REALDATA is None, reason="../shared/realdata (industrial_calibration_charuco_abb) is absent")
def test_real_abb_images_detect_with_the_preset() -> None:
    assert REALDATA is not None
    spec = boards.load_board("charuco-5x7-36mm")
    K_abb = np.array([[1352.02747, 0, 789.67065], [0, 1356.14287, 627.2995], [0, 0, 1]])
    rms = []
    for i in (0, 2, 15):  # 2: small blurry markers, most only recovered by refinement
        obs, _ = detect.detect_board(cv2.imread(str(REALDATA / "images" / f"{i}.png")), spec)
        assert obs.n_corners >= 20
        rms.append(pnp.solve_pnp(obs.object_points_m, obs.image_points_px, K_abb, np.zeros(5), covariance=False).rms_px)
    assert max(rms) < 1.0


def _moving_origin_saddles(gray: np.ndarray, start: np.ndarray, half: float) -> np.ndarray:
    """The saddle iteration written directly: the quadratic fitted in offsets from the current estimate."""
    img = np.asarray(gray, dtype=np.float64)
    out = start.astype(np.float64).copy()
    r = int(np.ceil(half)) + 2
    gy, gx = np.mgrid[-r : r + 1, -r : r + 1]
    for k, p0 in enumerate(out):
        c = np.rint(p0).astype(int)
        xs, ys = (c[0] + gx).ravel(), (c[1] + gy).ravel()
        vals = img[ys, xs]
        p = p0.copy()
        for _ in range(saddle.MAX_ITERATIONS):
            dx, dy = xs - p[0], ys - p[1]
            rr = dx**2 + dy**2
            w = np.exp(-0.5 * rr / (half / 2.0) ** 2) * (rr <= half**2)
            A = np.stack([dx * dx, dx * dy, dy * dy, dx, dy, np.ones_like(dx)], axis=1)
            coef = np.linalg.solve((A * w[:, None]).T @ A + 1e-9 * np.eye(6), (A * w[:, None]).T @ vals)
            a, b, cc, d, e = coef[:5]
            step = np.clip(-np.linalg.solve(np.array([[2 * a, b], [b, 2 * cc]]), [d, e]), -1.0, 1.0)
            p = p + step
            if np.all(np.abs(step) < saddle.CONVERGED_PX):
                break
        out[k] = p
    return out


@pytest.mark.slow
def test_fixed_origin_saddle_fit_equals_the_moving_origin_fit() -> None:
    """refine_saddles fits in offsets from each window's fixed centre (shared design matrix): the same
    saddles as fitting in offsets from the moving estimate, to far below 1e-3 px."""
    img, truth = _render("charuco-5x7-36mm")
    start = truth + np.random.default_rng(2).normal(0.0, 0.5, truth.shape)
    half = 4.0
    fast, ok = saddle.refine_saddles(img, start, half)
    assert ok.all()
    np.testing.assert_allclose(fast, _moving_origin_saddles(img, start, half), atol=1e-6)
