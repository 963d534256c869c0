"""ArUco detection with subpixel corners, board matching, and splitting by marker id."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from exocal import boards
from exocal.errors import ExocalError
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec
from exocal.vision import corners as edge_corners


@dataclass(frozen=True)
class Detection:
    """All markers of one dictionary found in one image."""

    dictionary: str
    ids: np.ndarray  # (M,) int
    corners_px: Array  # (M, 4, 2) [px], ArUco order TL, TR, BR, BL
    n_rejected: int  # candidate quads that did not decode
    image_size: tuple[int, int]  # (width, height) [px]

    @property
    def median_marker_px(self) -> float | None:
        return median_marker_px(self.corners_px)


@dataclass(frozen=True)
class BoardObservation:
    """The part of a detection that belongs to one board."""

    board: BoardSpec
    ids: np.ndarray  # (M,) int
    object_points_m: Array  # (4M, 3) [m] in the board frame (unscaled spec)
    image_points_px: Array  # (4M, 2) [px]
    marker_px: float | None = field(default=None)

    @property
    def n_corners(self) -> int:
        return len(self.image_points_px)


def median_marker_px(corners_px: Array) -> float | None:
    """Median marker edge length [px] over (M, 4, 2) corners, or None when empty."""
    c = np.asarray(corners_px, dtype=np.float64).reshape(-1, 4, 2)
    if len(c) == 0:
        return None
    edges = np.linalg.norm(c - np.roll(c, -1, axis=1), axis=2)
    return float(np.median(edges))


def _parameters() -> cv2.aruco.DetectorParameters:
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    p.cornerRefinementWinSize = 5
    p.cornerRefinementMaxIterations = 100
    p.cornerRefinementMinAccuracy = 0.001
    return p


def to_gray(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return image
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


#: ``corner_refine`` choices: straight-edge fits (default, see exocal.corners) or OpenCV's cornerSubPix.
CORNER_REFINE = ("edge", "subpix")


def detect_markers(
    image: np.ndarray, dictionary: str, refine_boards: list[BoardSpec] | None = None, corner_refine: str = "edge"
) -> Detection:
    """Detect markers of ``dictionary``; ``refine_boards`` recovers missed markers of known boards.

    Corners are refined by ``cornerSubPix`` and then, with ``corner_refine="edge"``,
    by straight-edge fits (markers whose edges are unclear keep the subpixel corners).
    """
    if corner_refine not in CORNER_REFINE:
        raise ExocalError(f"unknown corner refinement '{corner_refine}': expected one of {', '.join(CORNER_REFINE)}")
    gray = to_gray(image)
    dictionary_cv = boards.get_dictionary(dictionary)
    detector = cv2.aruco.ArucoDetector(dictionary_cv, _parameters(), cv2.aruco.RefineParameters())
    corners, ids, rejected = detector.detectMarkers(gray)
    for spec in refine_boards or []:
        if ids is None or len(ids) == 0:
            break
        corners, ids, rejected, _ = detector.refineDetectedMarkers(
            gray, boards.cv_grid_board(spec), corners, ids, rejected
        )
    if ids is None or len(ids) == 0:
        ids_arr = np.zeros(0, dtype=np.int64)
        corners_arr = np.zeros((0, 4, 2))
    else:
        ids_arr = np.asarray(ids, dtype=np.int64).reshape(-1)
        corners_arr = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
        # a marker decoded twice (refinement can re-add one) keeps its first copy
        _, first = np.unique(ids_arr, return_index=True)
        keep = np.sort(first)
        ids_arr, corners_arr = ids_arr[keep], corners_arr[keep]
        if corner_refine == "edge":
            gaps = [b.marker_separation_m / b.marker_length_m for b in refine_boards or []]
            corners_arr, _ = edge_corners.refine_corners(
                gray, corners_arr, dictionary_cv.markerSize + 2, min(gaps) if gaps else None
            )
    h, w = gray.shape[:2]
    return Detection(dictionary, ids_arr, corners_arr, len(rejected), (w, h))


def observe(detection: Detection, spec: BoardSpec) -> BoardObservation:
    """Keep the markers of ``spec`` (by id) with their board-frame corners."""
    geo = boards.geometry(spec)
    mask = np.isin(detection.ids, np.asarray(spec.ids)) if spec.dictionary == detection.dictionary else None
    if mask is None or not mask.any():
        return BoardObservation(spec, np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 2)))
    ids = detection.ids[mask]
    corners = detection.corners_px[mask]
    return BoardObservation(
        board=spec,
        ids=ids,
        object_points_m=geo.object_points(ids),
        image_points_px=corners.reshape(-1, 2),
        marker_px=median_marker_px(corners),
    )


def detect_boards(
    image: np.ndarray, specs: Mapping[str, BoardSpec], corner_refine: str = "edge"
) -> dict[str, BoardObservation]:
    """One detection pass per dictionary, split between ``specs`` by marker id.

    Raises :class:`~exocal.errors.BoardError` when two boards share ids.
    """
    boards.check_disjoint(dict(specs))
    by_dict: dict[str, list[BoardSpec]] = {}
    for spec in specs.values():
        by_dict.setdefault(spec.dictionary, []).append(spec)
    detections = {d: detect_markers(image, d, refine_boards=s, corner_refine=corner_refine) for d, s in by_dict.items()}
    return {name: observe(detections[spec.dictionary], spec) for name, spec in specs.items()}


def detect_board(image: np.ndarray, spec: BoardSpec, corner_refine: str = "edge") -> tuple[BoardObservation, Detection]:
    """Detect one board; also returns the raw detection (for diagnostics)."""
    det = detect_markers(image, spec.dictionary, refine_boards=[spec], corner_refine=corner_refine)
    return observe(det, spec), det


def describe_miss(detection: Detection, spec: BoardSpec) -> str:
    """Why no marker of ``spec`` was found: what was tried and the likely causes."""
    w, h = detection.image_size
    seen = ""
    if len(detection.ids):
        seen = f"; found {len(detection.ids)} markers of other ids {sorted(detection.ids.tolist())[:8]}"
    elif detection.n_rejected:
        seen = f"; {detection.n_rejected} square candidates did not decode"
    return (
        f"no marker of board '{spec.name or 'board'}' ({spec.dictionary}, ids {spec.ids[0]}..{spec.ids[-1]}) "
        f"in a {w}x{h} image{seen}. Likely causes: wrong dictionary or preset, board printed mirrored, "
        f"board too far or too small (markers need ~20 px), blur or glare"
    )
