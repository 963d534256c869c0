"""ArUco detection with subpixel corners, board matching, and splitting by marker id.

The one entry for every caller (solve, verify, the pool trackers, capture, render checks): a grid
board's observations are its marker corners, a ChArUco board's are its chessboard corners
(:mod:`exocal.vision.charuco`), both as a :class:`BoardObservation` in the board frame.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import cv2
import numpy as np

from exocal import boards
from exocal.errors import ExocalError
from exocal.schema import BoardSpec
from exocal.vision import charuco, noisy
from exocal.vision import corners as edge_corners
from exocal.vision.observation import BoardObservation, Detection, median_marker_px
from exocal.vision.recovered import check_recovered

__all__ = [
    "CORNER_REFINE",
    "BoardObservation",
    "Detection",
    "describe_miss",
    "detect_board",
    "detect_boards",
    "detect_markers",
    "median_marker_px",
    "observe",
    "to_gray",
]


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


def _gap_fraction(spec: BoardSpec) -> float:
    """White distance from a marker's edge to the next dark print, in marker lengths (the edge fit's
    profiles stay inside it): a grid board's separation, a ChArUco marker's margin in its square."""
    return boards.gap_m(spec) / spec.marker_length_m


def detect_markers(
    image: np.ndarray,
    dictionary: str,
    refine_boards: list[BoardSpec] | None = None,
    corner_refine: str = "edge",
    adapt_to_noise: bool = True,
) -> Detection:
    """Detect markers of ``dictionary``; ``refine_boards`` recovers missed markers of known boards.

    Corners are refined by ``cornerSubPix`` and then, with ``corner_refine="edge"``,
    by straight-edge fits (markers whose edges are unclear keep the subpixel corners).
    Markers ``refineDetectedMarkers`` recovers are kept only where the board's geometry predicts them
    (:func:`exocal.vision.recovered.check_recovered`); the counts are in the result.
    ``adapt_to_noise``: in images noisier than :data:`exocal.vision.noisy.NOISE_ABOVE_DN`, search a
    smoothed copy and OpenCV's default search only where ``refine_boards``' markers are missing or
    small (:mod:`exocal.vision.noisy`); False: always OpenCV's default search of the whole image.
    """
    if corner_refine not in CORNER_REFINE:
        raise ExocalError(f"unknown corner refinement '{corner_refine}': expected one of {', '.join(CORNER_REFINE)}")
    gray = to_gray(image)
    dictionary_cv = boards.get_dictionary(dictionary)
    detector = cv2.aruco.ArucoDetector(dictionary_cv, _parameters(), cv2.aruco.RefineParameters())
    noise_dn = noisy.noise_sigma_dn(gray) if adapt_to_noise else None
    search = None
    if noise_dn is not None:
        search = noisy.detect_noisy(gray, dictionary_cv, _parameters(), refine_boards or [], noise_dn)
    if search is None:
        corners, ids, rejected = detector.detectMarkers(gray)
        n_rejected = len(rejected)
    else:
        corners, ids, rejected, n_rejected = search.corners, search.ids, search.rejected, search.n_rejected
    added: list[int] = []
    n_refused = 0
    for spec in refine_boards or []:
        if ids is None or len(ids) == 0:
            break
        before = np.asarray(ids).copy()
        corners, ids, rejected, _ = detector.refineDetectedMarkers(gray, boards.cv_board(spec), corners, ids, rejected)
        if len(ids) > len(before):
            corners, ids, kept, refused = check_recovered(spec, gray, corners, ids, before)
            added, n_refused = added + kept, n_refused + refused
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
            gaps = [_gap_fraction(b) for b in refine_boards or []]
            corners_arr = _edge_refine(gray, corners_arr, dictionary_cv.markerSize + 2, min(gaps) if gaps else None)
    h, w = gray.shape[:2]
    recovered_ids = np.asarray(sorted(set(added) & set(ids_arr.tolist())), dtype=np.int64)
    return Detection(
        dictionary,
        ids_arr,
        corners_arr,
        n_rejected,
        (w, h),
        n_refused,
        recovered_ids,
        noise_dn,
        search is not None,
        0 if search is None else search.n_regions,
    )


def _edge_refine(gray: np.ndarray, corners_px: np.ndarray, cells: int, gap: float | None) -> np.ndarray:
    refined, _ = edge_corners.refine_corners(gray, corners_px, cells, gap)
    return refined


def observe(
    detection: Detection, spec: BoardSpec, image: np.ndarray | None = None, charuco_refine: str = "saddle"
) -> BoardObservation:
    """Keep the markers of ``spec`` (by id) with their board-frame corners.

    A ChArUco board needs the ``image`` (its chessboard corners are located in it) and keeps its
    chessboard corners instead (``charuco_refine``: see :data:`exocal.vision.charuco.CHARUCO_REFINE`).
    """
    if spec.kind == "charuco":
        if image is None:
            raise ExocalError(f"board '{spec.name or 'board'}' is a ChArUco board: its corners need the image")
        obs = charuco.observe_charuco(to_gray(image), detection, spec, charuco_refine)
        return _with_recovered(obs, detection)
    geo = boards.geometry(spec)
    mask = np.isin(detection.ids, np.asarray(spec.ids)) if spec.dictionary == detection.dictionary else None
    if mask is None or not mask.any():
        return BoardObservation(spec, np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 2)))
    ids = detection.ids[mask]
    corners = detection.corners_px[mask]
    obs = BoardObservation(
        board=spec,
        ids=ids,
        object_points_m=geo.object_points(ids),
        image_points_px=corners.reshape(-1, 2),
        marker_px=median_marker_px(corners),
    )
    return _with_recovered(obs, detection)


def _with_recovered(obs: BoardObservation, detection: Detection) -> BoardObservation:
    """The observation with the count of its own markers that refineDetectedMarkers recovered."""
    n = int(np.isin(detection.recovered_ids, np.asarray(obs.board.ids)).sum())
    return obs if n == 0 else dataclasses.replace(obs, n_markers_added=n)


def detect_boards(
    image: np.ndarray, specs: Mapping[str, BoardSpec], corner_refine: str = "edge", charuco_refine: str = "saddle"
) -> dict[str, BoardObservation]:
    """One detection pass per dictionary, split between ``specs`` by marker id.

    Raises :class:`~exocal.errors.BoardError` when two boards share ids.
    """
    boards.check_disjoint(dict(specs))
    gray = to_gray(image)
    by_dict: dict[str, list[BoardSpec]] = {}
    for spec in specs.values():
        by_dict.setdefault(spec.dictionary, []).append(spec)
    detections = {d: detect_markers(gray, d, refine_boards=s, corner_refine=corner_refine) for d, s in by_dict.items()}
    return {name: observe(detections[spec.dictionary], spec, gray, charuco_refine) for name, spec in specs.items()}


def detect_board(
    image: np.ndarray, spec: BoardSpec, corner_refine: str = "edge", charuco_refine: str = "saddle"
) -> tuple[BoardObservation, Detection]:
    """Detect one board; also returns the raw detection (for diagnostics)."""
    gray = to_gray(image)
    det = detect_markers(gray, spec.dictionary, refine_boards=[spec], corner_refine=corner_refine)
    return observe(det, spec, gray, charuco_refine), det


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
