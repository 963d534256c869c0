"""ChArUco detection: OpenCV's CharucoDetector locates the chessboard corners from the markers,
then exocal's saddle-point fit (:mod:`exocal.vision.saddle`) refines them.

The markers come from the shared per-dictionary detection (:func:`exocal.vision.detect.detect_markers`),
so one image is decoded once however many boards it holds. ``corner_refine`` of a ChArUco board:
``"saddle"`` (default) or ``"opencv"`` (CharucoDetector's own ``cornerSubPix`` corners).
Measured on exact renders and on the real ABB images: docs/benchmarks.md, "ChArUco corners".
"""

from __future__ import annotations

import cv2
import numpy as np

from exocal import boards
from exocal.boards.charuco import chessboard_corners
from exocal.errors import ExocalError
from exocal.schema import BoardSpec
from exocal.vision import saddle
from exocal.vision.observation import BoardObservation, Detection, median_marker_px

#: ``corner_refine`` choices of ChArUco corners.
CHARUCO_REFINE = ("saddle", "opencv")
#: Saddle window half-size as a fraction of the white margin between a chessboard corner and the
#: nearest marker (in px), and its bounds [px].
WINDOW_FRACTION = 0.7
MIN_WINDOW_PX = 2.0
MAX_WINDOW_PX = 8.0


def margin_fraction(spec: BoardSpec) -> float:
    """White margin between a marker and its square's edge, in marker lengths."""
    return boards.gap_m(spec) / spec.marker_length_m


def observe_charuco(
    gray: np.ndarray, detection: Detection, spec: BoardSpec, corner_refine: str = "saddle"
) -> BoardObservation:
    """The chessboard corners of ``spec`` located from the markers of ``detection`` (empty when none)."""
    if corner_refine not in CHARUCO_REFINE:
        raise ExocalError(
            f"unknown ChArUco corner refinement '{corner_refine}': expected one of {', '.join(CHARUCO_REFINE)}"
        )
    empty = BoardObservation(
        spec, np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 2)), None, np.zeros(0, dtype=np.int64)
    )
    if spec.dictionary != detection.dictionary:
        return empty
    mask = np.isin(detection.ids, np.asarray(spec.ids))
    if not mask.any():
        return empty
    marker_ids = detection.ids[mask]
    marker_corners = detection.corners_px[mask]
    board = boards.cv_charuco_board(spec)
    detector = cv2.aruco.CharucoDetector(board)
    corners, ids, _, _ = detector.detectBoard(
        gray,
        markerCorners=[c.reshape(1, 4, 2).astype(np.float32) for c in marker_corners],
        markerIds=marker_ids.reshape(-1, 1).astype(np.int32),
    )
    if ids is None or len(ids) == 0:
        return BoardObservation(
            spec, empty.ids, empty.object_points_m, empty.image_points_px, median_marker_px(marker_corners), marker_ids
        )
    corner_ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    pts = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    marker_px = median_marker_px(marker_corners)
    if corner_refine == "saddle" and marker_px is not None:
        half = np.clip(WINDOW_FRACTION * margin_fraction(spec) * marker_px, MIN_WINDOW_PX, MAX_WINDOW_PX)
        pts, _ = saddle.refine_saddles(gray, pts, half)
    order = np.argsort(corner_ids, kind="stable")
    corner_ids, pts = corner_ids[order], pts[order]
    return BoardObservation(
        board=spec,
        ids=corner_ids,
        object_points_m=chessboard_corners(spec)[corner_ids],  # boards.geometry(spec).object_points, no markers
        image_points_px=pts,
        marker_px=marker_px,
        marker_ids=np.sort(marker_ids),
        n_markers_added=0,
    )
