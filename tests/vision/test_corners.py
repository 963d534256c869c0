"""corners: straight-edge corner refinement on homography-rendered boards (exact truth) with sensor noise."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import synth

from exocal import boards
from exocal.geometry import se3
from exocal.vision import corners, detect, pnp

SENSOR_NOISE_DN = 2.0
EDGE_MEDIAN_TOL_PX = 0.1  # edge fits: measured ~0.02 px on ~90 px markers
SUBPIX_RATIO = 3.0  # cornerSubPix is pulled into the marker: measured ~0.1-0.2 px here
CELLS = 8  # DICT_6X6 marker side in bits incl. the border


@pytest.fixture(scope="module")
def view() -> tuple[np.ndarray, np.ndarray, object]:
    """(noisy BGR image, T_board_in_cam, spec): even-larger-4x4 at 0.5 m, tilted ~25 deg, ~90 px markers."""
    spec = boards.load_board("even-larger-4x4")
    T = se3.make_T(se3.rpy_to_R([np.pi + 0.35, 0.25, 0.3]), [0.03, -0.02, 0.5])
    img = synth.board_image_in_camera(spec, T, synth.K_TRUE)
    rng = np.random.default_rng(0)
    noisy = np.clip(img + rng.normal(0, SENSOR_NOISE_DN, img.shape), 0, 255).astype(np.uint8)
    return noisy, T, spec


def _errors(obs: detect.BoardObservation, T: np.ndarray) -> np.ndarray:
    truth = pnp.project(obs.object_points_m, T, synth.K_TRUE, np.zeros(5))
    return np.linalg.norm(obs.image_points_px - truth, axis=1)


def test_edge_refinement_beats_subpix(view: tuple) -> None:
    img, T, spec = view
    edge, _ = detect.detect_board(img, spec, corner_refine="edge")
    sub, _ = detect.detect_board(img, spec, corner_refine="subpix")
    assert edge.n_corners == sub.n_corners == 4 * len(spec.ids)
    assert edge.marker_px is not None and 60 < edge.marker_px < 130
    e_edge, e_sub = np.median(_errors(edge, T)), np.median(_errors(sub, T))
    print(f"median corner error: edge {e_edge:.3f} px, subpix {e_sub:.3f} px")
    assert e_edge < EDGE_MEDIAN_TOL_PX, f"edge median {e_edge:.3f} px"
    assert e_sub > SUBPIX_RATIO * e_edge, f"subpix {e_sub:.3f} px vs edge {e_edge:.3f} px"
    assert np.percentile(_errors(edge, T), 95) < 2 * EDGE_MEDIAN_TOL_PX


def test_refine_corners_directly(view: tuple) -> None:
    img, T, spec = view
    sub, _ = detect.detect_board(img, spec, corner_refine="subpix")
    gray = detect.to_gray(img)
    gap = spec.marker_separation_m / spec.marker_length_m
    out, ok = corners.refine_corners(gray, sub.image_points_px.reshape(-1, 4, 2), CELLS, gap)
    assert out.shape == (len(spec.ids), 4, 2) and ok.all()
    refined = detect.BoardObservation(spec, sub.ids, sub.object_points_m, out.reshape(-1, 2))
    assert np.median(_errors(refined, T)) < EDGE_MEDIAN_TOL_PX


def test_unclear_edge_keeps_input_corners(view: tuple) -> None:
    img, _, spec = view
    sub, _ = detect.detect_board(img, spec, corner_refine="subpix")
    c_in = sub.image_points_px.reshape(-1, 4, 2)
    gray = detect.to_gray(img).copy()
    # paint the white outside one edge (top-left -> top-right) of the first marker dark: no edge to fit there
    a, b = c_in[0, 0], c_in[0, 1]
    centre = c_in[0].mean(axis=0)
    n = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
    if n @ ((a + b) / 2 - centre) < 0:
        n = -n
    quad = np.array([a - 0.2 * (b - a), b + 0.2 * (b - a), b + 0.2 * (b - a) + 12 * n, a - 0.2 * (b - a) + 12 * n])
    cv2.fillConvexPoly(gray, np.round(quad).astype(np.int32), 0)
    gap = spec.marker_separation_m / spec.marker_length_m
    out, ok = corners.refine_corners(gray, c_in, CELLS, gap)
    assert not ok[0]
    np.testing.assert_array_equal(out[0], c_in[0])  # unchanged, bit for bit
    assert ok[1:].sum() >= len(ok) - 3  # neighbours whose gap was painted may drop too; the rest refine
    assert corners.refine_marker(gray, c_in[0]) is None


def test_profile_half_length_limits() -> None:
    # a fraction of the smaller of border cell and gap, clipped to [MIN_HALF_PX, MAX_HALF_PX]
    f = corners.HALF_FRACTION
    marker = 25.0  # [px]: cell 3.125 px, gap 2.5 px -> the gap decides
    assert corners.profile_half_px(marker, 8, 0.1) == pytest.approx(f * 0.1 * marker)
    assert corners.MIN_HALF_PX < f * 0.1 * marker < corners.MAX_HALF_PX
    assert corners.profile_half_px(marker, 8, None) == pytest.approx(min(f * marker / 8, corners.MAX_HALF_PX))
    assert corners.profile_half_px(1000.0, 8, 0.1) == corners.MAX_HALF_PX
    assert corners.profile_half_px(5.0, 8, 0.1) == corners.MIN_HALF_PX


def test_all_markers_at_once_equal_one_at_a_time(view: tuple) -> None:
    """refine_edge_lines (every marker in one remap) gives refine_marker's corners for each marker."""
    img, _, _ = view
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    det = detect.detect_markers(img, "DICT_6X6_250", corner_refine="subpix")
    rng = np.random.default_rng(4)
    start = det.corners_px + rng.normal(0, 0.3, det.corners_px.shape)  # detector-like start, off by ~0.3 px
    start[0, 1] += 6.0  # one marker pushed off its edges: refused by both
    start = np.concatenate([start, start[1:2] * 0.5 + 400.0])  # a smaller copy of a marker, on the grey background
    out, ok = corners.refine_edge_lines(gray, start, CELLS, 0.25)
    assert not ok[0] and ok[1:-1].all()
    for m in range(len(start)):
        side = float(np.mean(np.linalg.norm(start[m] - np.roll(start[m], -1, axis=0), axis=1)))
        ref = corners.refine_marker(gray, start[m], corners.profile_half_px(side, CELLS, 0.25))
        if ref is None:
            assert not ok[m] and np.array_equal(out[m], start[m])
        else:
            assert ok[m]
            np.testing.assert_allclose(out[m], ref, atol=1e-9)
