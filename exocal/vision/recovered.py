"""Markers ``refineDetectedMarkers`` recovers are checked against the board before they are kept.

OpenCV's refinement projects the board's missing markers through the detected ones and accepts a
rejected candidate quad near a prediction if its bits are within ``errorCorrectionRate`` x
``maxCorrectionBits`` of the expected code (3 x 5 = 15 of 36 bits for DICT_6X6): an all-black
square "decodes" as many ids, so the black squares of a ChArUco-like print come back as markers
that are not printed. A recovered marker is kept only if

* its corners lie within ``GEOMETRY_TOL`` marker edges of the board-plane homography of the
  markers detected without help (when at least two were), and
* its inner cells, read again from the image in the corner order it was given, correlate with its
  code by at least ``MIN_CODE_CORRELATION`` (a black square shows no code at all).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from exocal import boards
from exocal.schema import BoardSpec

#: Largest corner distance from the homography's prediction, in marker edges (recovered printed
#: markers of the real ABB images: <= 0.14).
GEOMETRY_TOL = 0.25
#: Least correlation of a recovered marker's cells with its code.
MIN_CODE_CORRELATION = 0.45
#: Inner cells whose intensities spread less than this [DN] show no code.
MIN_CELL_STD_DN = 4.0
CELL_PX = 6


def code_correlation(gray: np.ndarray, quad_px: np.ndarray, marker_id: int, dictionary: cv2.aruco.Dictionary) -> float:
    """Pearson correlation of the inner cells read at ``quad_px`` (4, 2) [px] (TL, TR, BR, BL) with
    ``marker_id``'s code; 0 when the cells show no contrast (an all-black square).

    Printed markers read at >= 0.5 even blurred at ~4 px per cell (0.51..0.95 measured on the real
    ABB images); a square without a code correlates only by noise."""
    n = int(dictionary.markerSize)
    cells = n + 2
    side = cells * CELL_PX
    dst = np.array([[0, 0], [side, 0], [side, side], [0, side]], dtype=np.float32)
    H = cv2.getPerspectiveTransform(np.asarray(quad_px, dtype=np.float32).reshape(4, 2), dst)
    patch = cv2.warpPerspective(gray, H, (side, side), flags=cv2.INTER_LINEAR).astype(np.float64)
    inner = patch.reshape(cells, CELL_PX, cells, CELL_PX)[:, 1:-1, :, 1:-1].mean(axis=(1, 3))[1:-1, 1:-1]
    code = cv2.aruco.Dictionary.getBitsFromByteList(dictionary.bytesList[marker_id : marker_id + 1], n)
    v, c = inner.reshape(-1), np.asarray(code, dtype=np.float64).reshape(-1)
    if v.std() < MIN_CELL_STD_DN or c.std() == 0.0:
        return 0.0
    return float(np.corrcoef(v, c)[0, 1])


def check_recovered(
    spec: BoardSpec, gray: np.ndarray, corners: Sequence[np.ndarray], ids: np.ndarray, before_ids: np.ndarray
) -> tuple[list[np.ndarray], np.ndarray, list[int], int]:
    """Drop recovered markers (ids not in ``before_ids``) that do not fit ``spec``'s print.

    Returns (corners, ids (M, 1) int32, the kept recovered ids, refused) in OpenCV's list form.
    """
    dictionary = boards.get_dictionary(spec.dictionary)
    flat_ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    quads = [np.asarray(c, dtype=np.float64).reshape(4, 2) for c in corners]
    before = set(np.asarray(before_ids, dtype=np.int64).reshape(-1).tolist())
    geo = boards.geometry(spec)
    on_board = set(spec.ids)
    base = [k for k, i in enumerate(flat_ids) if int(i) in before and int(i) in on_board]
    H = None
    if len(base) >= 2:
        obj = np.concatenate([geo.corners_by_id[int(flat_ids[k])][:, :2] for k in base])
        img = np.concatenate([quads[k] for k in base])
        H, _ = cv2.findHomography(obj, img, method=0)
    keep: list[int] = []
    kept: list[int] = []
    refused = 0
    for k, marker_id in enumerate(flat_ids):
        if int(marker_id) in before:
            keep.append(k)
            continue
        ok = code_correlation(gray, quads[k], int(marker_id), dictionary) >= MIN_CODE_CORRELATION
        if ok and H is not None and int(marker_id) in on_board:
            pred = cv2.perspectiveTransform(geo.corners_by_id[int(marker_id)][None, :, :2], H)[0]
            edge = float(np.mean(np.linalg.norm(quads[k] - np.roll(quads[k], -1, axis=0), axis=1)))
            ok = float(np.max(np.linalg.norm(pred - quads[k], axis=1))) <= GEOMETRY_TOL * edge
        if ok:
            keep.append(k)
            kept.append(int(marker_id))
        else:
            refused += 1
    out_corners = [quads[k].reshape(1, 4, 2).astype(np.float32) for k in keep]
    return out_corners, flat_ids[keep].reshape(-1, 1).astype(np.int32), kept, refused
