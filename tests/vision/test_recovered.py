"""Large boards and refineDetectedMarkers: a 20x20 board (400 markers) through the edge refinement, and
markers OpenCV "recovers" on black squares of a ChArUco-like print refused by the board check."""

from __future__ import annotations

import cv2
import numpy as np

from exocal import boards
from exocal.schema import BoardSpec
from exocal.vision import corners, detect, recovered, remap

PX_PER_M = 2400.0
QUIET_PX = 30
#: Edge-fit corners of the frontal, pixel-aligned print (exact corners at whole-pixel edges).
CORNER_TOL_PX = 0.1


def _grid(n: int, dictionary: str) -> BoardSpec:
    return BoardSpec(
        name=f"grid-{n}x{n}", dictionary=dictionary, markers_x=n, markers_y=n, marker_length_m=0.01,
        marker_separation_m=0.0025, ids=list(range(n * n)),
    )  # fmt: skip


def _print(spec: BoardSpec) -> np.ndarray:
    img = boards.board_image(spec, PX_PER_M)
    return cv2.copyMakeBorder(img, QUIET_PX, QUIET_PX, QUIET_PX, QUIET_PX, cv2.BORDER_CONSTANT, value=255)


def _marker_px(spec: BoardSpec, marker_id: int) -> np.ndarray:
    """(4, 2) [px] true corners (pixel-edge coordinates - 0.5: OpenCV's pixel centres)."""
    w, h = boards.extent_m(spec)
    c = boards.geometry(spec).corners_by_id[marker_id]
    return np.column_stack([(c[:, 0] + w / 2) * PX_PER_M, (h / 2 - c[:, 1]) * PX_PER_M]) + QUIET_PX - 0.5


def test_400_marker_board_edge_refinement_does_not_hit_the_remap_limit() -> None:
    spec = _grid(20, "DICT_4X4_1000")
    n_rows = 400 * 4 * corners.GRADIENT_SAMPLES  # the gradient stage's profiles, one remap row each
    assert n_rows > np.iinfo(np.int16).max > remap.REMAP_MAX_ROWS
    obs, det = detect.detect_board(_print(spec), spec, corner_refine="edge")
    assert obs.n_markers == 400 and det.n_recovered == 0
    err = [np.linalg.norm(det.corners_px[k] - _marker_px(spec, int(i)), axis=1).max() for k, i in enumerate(det.ids)]
    assert max(err) < CORNER_TOL_PX


def test_markers_recovered_on_black_squares_are_refused() -> None:
    spec = _grid(15, "DICT_6X6_250")  # maxCorrectionBits 5: refinement accepts 15 bit errors
    img = _print(spec)
    hidden = []
    for k, marker_id in enumerate(spec.ids):  # a ChArUco-like print: every other marker is a black square
        if sum(divmod(k, 15)) % 2:
            (x0, y0), (x1, y1) = np.rint(_marker_px(spec, marker_id)[[0, 2]] + 0.5).astype(int)
            img[y0:y1, x0:x1] = 0
            hidden.append(marker_id)
    dictionary = boards.get_dictionary(spec.dictionary)
    cv_detector = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters(), cv2.aruco.RefineParameters())
    c, ids, rej = cv_detector.detectMarkers(img)
    _, ids_cv, _, _ = cv_detector.refineDetectedMarkers(img, boards.cv_board(spec), c, ids, rej)
    fake = set(np.asarray(ids_cv).reshape(-1).tolist()) & set(hidden)
    assert len(fake) >= 5  # OpenCV alone brings back markers that are not printed
    det = detect.detect_markers(img, spec.dictionary, refine_boards=[spec])
    assert not set(det.ids.tolist()) & set(hidden)
    assert len(det.ids) == 113 and det.n_recovered == 0 and det.n_recovered_refused >= len(fake)
    obs = detect.observe(det, spec)
    assert obs.n_markers == 113 and obs.n_markers_added == 0


def test_printed_markers_recovered_are_kept_and_counted() -> None:
    spec = _grid(4, "DICT_6X6_250")
    img = _print(spec)
    (x0, y0), (x1, _) = np.rint(_marker_px(spec, 5)[[0, 2]] + 0.5).astype(int)
    cell = (x1 - x0) // 8
    for r, c in ((1, 1), (2, 4), (3, 2), (4, 5), (5, 3), (6, 6)):  # 6 bit errors: more than detection takes
        patch = img[y0 + r * cell : y0 + (r + 1) * cell, x0 + c * cell : x0 + (c + 1) * cell]
        patch[:] = 255 - patch
    assert 5 not in detect.detect_markers(img, spec.dictionary).ids
    det = detect.detect_markers(img, spec.dictionary, refine_boards=[spec])
    assert 5 in det.ids and det.n_recovered == 1 and det.n_recovered_refused == 0
    assert detect.observe(det, spec).n_markers_added == 1
    other = BoardSpec(
        name="other", dictionary="DICT_6X6_250", markers_x=2, markers_y=1, marker_length_m=0.01,
        marker_separation_m=0.001, ids=[100, 101],
    )  # fmt: skip
    both = detect.detect_boards(img, {"mine": spec, "other": other})
    assert both["mine"].n_markers_added == 1 and both["other"].n_markers_added == 0  # counted per board
    dictionary = boards.get_dictionary(spec.dictionary)
    quad = det.corners_px[list(det.ids).index(5)]
    assert recovered.code_correlation(img, quad, 5, dictionary) > recovered.MIN_CODE_CORRELATION
    assert recovered.code_correlation(img, quad, 6, dictionary) < recovered.MIN_CODE_CORRELATION
