"""noisy: the noise estimate, and detection of noisy images (smoothed copy + default search in regions)
against OpenCV's default search of the whole image, on homography renders with known truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import synth

from exocal import boards
from exocal.geometry import se3
from exocal.vision import detect, noisy, pnp

#: The noise estimate within this fraction of the true sigma (white noise on a rendered board).
NOISE_REL_TOL = 0.1
#: Corners of the noisy-image search vs the default search, markers of ~30-45 px without lens blur
#: (measured on the speed benchmark's frames: <= 0.0011 px at 4-10 DN).
SAME_CORNER_TOL_PX = 0.01
SPEC = boards.load_board("even-larger-4x4")


def _frame(T: np.ndarray, noise_dn: float, seed: int, blur_px: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(gray image with sensor noise on the colour image, as the benchmark adds it; the clean gray)."""
    img = synth.board_image_in_camera(SPEC, T, synth.K_TRUE, ss=2, lens_blur_px=blur_px)
    noisy_img = np.clip(img + np.random.default_rng(seed).normal(0, noise_dn, img.shape), 0, 255).astype(np.uint8)
    return detect.to_gray(noisy_img), detect.to_gray(img)


def _pose(z_m: float, tilt: tuple[float, float, float] = (0.3, 0.2, 0.4)) -> np.ndarray:
    return se3.make_T(se3.rpy_to_R([np.pi + tilt[0], tilt[1], tilt[2]]), [0.02, -0.01, z_m])


def _by_id(det: detect.Detection) -> dict[int, np.ndarray]:
    return {int(i): c for i, c in zip(det.ids, det.corners_px, strict=True) if int(i) in SPEC.ids}


@pytest.mark.parametrize("sigma", [2.0, 5.0, 10.0])
def test_noise_estimate_on_a_board_image(sigma: float) -> None:
    _, clean = _frame(_pose(0.8), 0.0, 0)
    gray = np.clip(clean + np.random.default_rng(1).normal(0, sigma, clean.shape), 0, 255).astype(np.uint8)
    assert noisy.noise_sigma_dn(gray) == pytest.approx(sigma, rel=NOISE_REL_TOL)
    assert noisy.noise_sigma_dn(clean) < 0.5  # the render's own edges and shading do not count
    assert noisy.noise_sigma_dn(np.zeros((2, 2), np.uint8)) == 0.0


def test_clean_image_keeps_the_default_search_bit_for_bit() -> None:
    gray, _ = _frame(_pose(0.8), 2.0, 2)  # 2 DN colour noise: ~1.4 DN gray, below NOISE_ABOVE_DN
    auto = detect.detect_markers(gray, SPEC.dictionary, [SPEC])
    default = detect.detect_markers(gray, SPEC.dictionary, [SPEC], adapt_to_noise=False)
    assert auto.noise_dn is not None and auto.noise_dn < noisy.NOISE_ABOVE_DN and not auto.smoothed
    np.testing.assert_array_equal(auto.ids, default.ids)
    np.testing.assert_array_equal(auto.corners_px, default.corners_px)


@pytest.mark.parametrize(("z_m", "seed"), [(0.8, 3), (1.0, 4)])
def test_noisy_image_same_markers_and_corners_as_the_default_search(z_m: float, seed: int) -> None:
    T = _pose(z_m)
    gray, _ = _frame(T, 8.0, seed)  # ~5.3 DN gray
    auto = detect.detect_markers(gray, SPEC.dictionary, [SPEC])
    default = detect.detect_markers(gray, SPEC.dictionary, [SPEC], adapt_to_noise=False)
    assert auto.smoothed and auto.noise_dn == pytest.approx(8.0 * 0.668, rel=NOISE_REL_TOL)
    a, b = _by_id(auto), _by_id(default)
    assert sorted(a) == sorted(b) == SPEC.ids
    diff = max(float(np.abs(a[i] - b[i]).max()) for i in a)
    assert diff < SAME_CORNER_TOL_PX, f"corners differ by {diff:.4f} px"
    truth = pnp.project(boards.geometry(SPEC).object_points(np.asarray(sorted(a))), T, synth.K_TRUE, np.zeros(5))
    err = np.linalg.norm(np.concatenate([a[i] for i in sorted(a)]) - truth, axis=1)
    assert np.median(err) < 0.1


@pytest.mark.slow
def test_far_small_markers_are_searched_again_and_all_found() -> None:
    """~20 px markers behind a 0.7 px lens blur at 8 DN: the smoothed copy alone decodes 14 of the 16;
    the regions find every marker the default search finds, with its corners."""
    T = _pose(2.2, (0.2, 0.1, 0.3))
    gray, _ = _frame(T, 8.0, 5, blur_px=0.7)
    dic = boards.get_dictionary(SPEC.dictionary)
    candidate_params = detect._parameters()
    candidate_params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
    smoothed = cv2.GaussianBlur(gray, noisy.SMOOTH_KERNEL, 0)
    _, ids_smoothed, _ = cv2.aruco.ArucoDetector(dic, candidate_params, cv2.aruco.RefineParameters()).detectMarkers(
        smoothed
    )
    auto = detect.detect_markers(gray, SPEC.dictionary, [SPEC])
    default = detect.detect_markers(gray, SPEC.dictionary, [SPEC], adapt_to_noise=False)
    assert auto.smoothed and auto.n_regions_searched >= 1
    a, b = _by_id(auto), _by_id(default)
    assert len(ids_smoothed) < len(b) == 16  # the smoothed copy alone loses markers here
    assert sorted(a) == sorted(b)
    diff = max(float(np.abs(a[i] - b[i]).max()) for i in a)
    assert diff < SAME_CORNER_TOL_PX, f"corners differ by {diff:.4f} px"


def test_a_board_barely_found_gets_the_default_search() -> None:
    blank = np.random.default_rng(6).normal(128, 8, (480, 640)).clip(0, 255).astype(np.uint8)
    assert noisy.noise_sigma_dn(blank) > noisy.NOISE_ABOVE_DN
    dic = boards.get_dictionary(SPEC.dictionary)
    assert noisy.detect_noisy(blank, dic, detect._parameters(), [SPEC], 8.0) is None
    assert noisy.detect_noisy(blank, dic, detect._parameters(), [], 8.0) is None  # no board to check against
    det = detect.detect_markers(blank, SPEC.dictionary, [SPEC])
    assert len(det.ids) == 0 and not det.smoothed


def test_region_search_parameters_keep_the_image_pixel_limits() -> None:
    params = detect._parameters()
    full = (1920, 1080)
    for crop in [(50, 80), (137, 211), (1080, 1919)]:
        p = noisy._for_crop(params, full, crop)
        assert int(p.minMarkerPerimeterRate * max(crop)) == int(params.minMarkerPerimeterRate * max(full))
        assert int(p.maxMarkerPerimeterRate * max(crop)) == int(params.maxMarkerPerimeterRate * max(full))
    copy = noisy._copy(params)
    assert copy.cornerRefinementMethod == params.cornerRefinementMethod and copy is not params


def test_merge_joins_overlapping_boxes_only() -> None:
    boxes = [(0, 0, 10, 10), (50, 50, 60, 60), (5, 5, 20, 20), (19, 0, 30, 6), (100, 100, 110, 110)]
    assert sorted(noisy._merge(boxes)) == [(0, 0, 30, 20), (50, 50, 60, 60), (100, 100, 110, 110)]
    assert noisy._merge([]) == []


def test_corner_subpix_is_detect_markers_own_refinement() -> None:
    gray, _ = _frame(_pose(0.8), 2.0, 7)
    dic = boards.get_dictionary(SPEC.dictionary)
    raw_params = detect._parameters()
    raw_params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
    raw, ids, _ = cv2.aruco.ArucoDetector(dic, raw_params, cv2.aruco.RefineParameters()).detectMarkers(gray)
    sub, ids2, _ = cv2.aruco.ArucoDetector(dic, detect._parameters(), cv2.aruco.RefineParameters()).detectMarkers(gray)
    np.testing.assert_array_equal(np.asarray(ids), np.asarray(ids2))
    mine = noisy.corner_subpix(gray, np.asarray(raw, np.float32).reshape(-1, 4, 2), 8, detect._parameters())
    np.testing.assert_allclose(mine, np.asarray(sub).reshape(-1, 4, 2), atol=1e-3)
