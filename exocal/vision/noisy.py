"""ArUco markers in noisy images: found on a smoothed copy, OpenCV's own search where that is not enough.

``detectMarkers`` thresholds the image at three window sizes (3, 13, 23 px): a pixel is "dark" when
it is ``adaptiveThreshConstant`` (7 DN) below its window's mean, and every contour of every threshold
image is traced. Sensor noise of a few DN against those 7 DN breaks the threshold images into ~10^5
specks, and tracing them is most of the detection time (1080p, one core: 7 ms at 1.3 DN, 46-55 ms at
5.3 DN, 86 ms at 8 DN of noise on the gray image).

Above :data:`NOISE_ABOVE_DN` of estimated noise (:func:`noise_sigma_dn`), markers are first searched
on a copy smoothed by a 3x3 Gaussian (noise / 2.7), with OpenCV's parameters; their corners are then
refined by ``cornerSubPix`` on the image itself, with the window ``detectMarkers`` would use
(:func:`corner_subpix`). That window is the full ``cornerRefinementWinSize`` (5 px) only for markers
of 15 px cells (120 px with DICT_6X6) or more; below, ``cornerSubPix`` moves little from the integer
polygon corners of the candidate, which differ between the smoothed copy and the image, and the
edge fits then start elsewhere (MuJoCo renders, 36-57 px markers, 1 px blur, 6 DN: more corners
> 0.5 px off). Smoothing can also lose small markers. So regions are searched again with OpenCV's
default parameters on the image itself: around each marker found with a smaller window (whose
corners are replaced by the region's) and around each board marker the smoothed search missed (its
position predicted by the homography of the board's markers found). A region is a crop with a
margin wider than the largest threshold window and the perimeter limits kept in the whole image's
pixels, so OpenCV sees the same pixels there as in the whole image and finds the same markers with
the same corners (up to the order OpenCV meets equal candidates in: on the MuJoCo renders at 6 DN
~1 marker in 300 starts from another candidate of its group, ~1 px away). The smoothed copy is
thus mostly a fast way to find where the boards are: the default search of a board's region costs
its area, not the frame's. A board with fewer than :data:`MIN_FOUND`
markers found gets OpenCV's default search of the whole image, as below the noise threshold.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from exocal import boards
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec

#: Estimated noise [DN, 1 sigma] above which the smoothed search is used. The real ABB images
#: estimate at ~1.8 DN, the speed benchmark's 2 DN (colour) frames at ~1.4 DN on the gray image.
NOISE_ABOVE_DN = 3.0
SMOOTH_KERNEL = (3, 3)
#: Fewer markers of a board found on the smoothed copy than this: the whole image is searched.
MIN_FOUND = 2
#: Margin [px] of a search region beyond the predicted marker's prediction error (its side, at
#: least 16 px): more than half the largest threshold window (23 px).
REGION_MARGIN_PX = 16.0
#: Every ROW_STEP-th row is used by :func:`noise_sigma_dn`.
ROW_STEP = 8
#: Median of |second difference| of white noise of unit sigma: 0.6745 * sqrt(1 + 4 + 1).
_MEDIAN_ABS_D2 = 0.6744897501960817 * np.sqrt(6.0)

Box = tuple[int, int, int, int]  # x0, y0, x1, y1 [px], end exclusive


@dataclass(frozen=True)
class NoisySearch:
    """Markers of the noisy-image search, in OpenCV's list form."""

    corners: list[np.ndarray]  # (1, 4, 2) float32 [px] each
    ids: np.ndarray  # (M, 1) int32
    rejected: list[np.ndarray]  # undecoded candidates of the regions searched with the defaults
    n_rejected: int  # undecoded candidates of the smoothed search and of the regions
    n_regions: int  # regions searched again with the default parameters


def noise_sigma_dn(gray: np.ndarray) -> float:
    """Robust 1-sigma of the pixel noise [DN] of an (H, W) uint8 image (~0.3 ms at 1080p).

    The median of ``|I[x-1] - 2 I[x] + I[x+1]|`` along every ROW_STEP-th row, divided by its value
    for unit white noise (the median ignores the few pixels on edges; smooth shading cancels),
    interpolated inside its integer histogram bin.
    """
    rows = np.ascontiguousarray(gray[ROW_STEP // 2 :: ROW_STEP])
    if rows.shape[0] == 0 or rows.shape[1] < 3:
        return 0.0
    d2 = cv2.filter2D(rows, cv2.CV_16S, np.array([[1.0, -2.0, 1.0]], np.float32), borderType=cv2.BORDER_REPLICATE)
    hist = cv2.calcHist([cv2.convertScaleAbs(d2[:, 1:-1])], [0], None, [256], [0, 256]).ravel()
    cum = np.cumsum(hist)
    half = cum[-1] / 2.0
    k = int(np.searchsorted(cum, half))
    below = cum[k - 1] if k > 0 else 0.0
    median = max(k - 0.5 + (half - below) / max(float(hist[k]), 1.0), 0.0)
    return float(median / _MEDIAN_ABS_D2)


def detect_noisy(
    gray: np.ndarray,
    dictionary: cv2.aruco.Dictionary,
    params: cv2.aruco.DetectorParameters,
    specs: Sequence[BoardSpec],
    noise_dn: float,
) -> NoisySearch | None:
    """The noisy-image search for ``specs``' markers in ``gray`` with ``params`` (``CORNER_REFINE_SUBPIX``);
    None where OpenCV's default search of the whole image is needed (noise at or below
    NOISE_ABOVE_DN, no board given, a board with fewer than MIN_FOUND markers found)."""
    if noise_dn <= NOISE_ABOVE_DN or not specs:
        return None
    candidate_params = _copy(params)
    candidate_params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
    detector = cv2.aruco.ArucoDetector(dictionary, candidate_params, cv2.aruco.RefineParameters())
    found_corners, found_ids, rejected = detector.detectMarkers(cv2.GaussianBlur(gray, SMOOTH_KERNEL, 0))
    cells = int(dictionary.markerSize) + 2 * int(params.markerBorderBits)
    raw = np.asarray(found_corners, np.float32).reshape(-1, 4, 2)
    quads = corner_subpix(gray, raw, cells, params)
    ids: list[int] = [] if found_ids is None else [int(i) for i in np.asarray(found_ids).reshape(-1)]
    window = subpix_window(raw, cells, params)
    small = {i for i, win in zip(ids, window, strict=True) if win < int(params.cornerRefinementWinSize)}
    boxes = [_box(q, gray.shape) for q in quads[[i in small for i in ids]]]
    for spec in specs:
        missing = _missing_quads(spec, quads, ids, gray.shape)
        if missing is None:
            return None
        boxes += [_box(q, gray.shape) for q in missing]
    regions = _merge(boxes)
    by_id = {i: q for i, q in zip(ids, quads, strict=True)}
    rejected_regions: list[np.ndarray] = []
    n_rejected = len(rejected)
    h, w = gray.shape[:2]
    for x0, y0, x1, y1 in regions:
        crop = np.ascontiguousarray(gray[y0:y1, x0:x1])
        region_params = _for_crop(params, (w, h), crop.shape)
        region = cv2.aruco.ArucoDetector(dictionary, region_params, cv2.aruco.RefineParameters())
        c_region, ids_region, rejected_region = region.detectMarkers(crop)
        offset = np.array([x0, y0], dtype=np.float32)
        region_ids = [] if ids_region is None else [int(i) for i in np.asarray(ids_region).reshape(-1)]
        for c, marker_id in zip(c_region, region_ids, strict=True):
            if marker_id not in by_id or marker_id in small:  # missing, or small: the region's corners
                by_id[marker_id] = np.asarray(c, np.float32).reshape(4, 2) + offset
                small.discard(marker_id)
        rejected_regions += [r + offset for r in rejected_region]
        n_rejected += len(rejected_region)
    corners = [q.reshape(1, 4, 2) for q in by_id.values()]
    ids_out = np.asarray(list(by_id), np.int32).reshape(-1, 1)
    return NoisySearch(corners, ids_out, rejected_regions, n_rejected, len(regions))


def corner_subpix(
    gray: np.ndarray, quads_px: np.ndarray, cells: int, params: cv2.aruco.DetectorParameters
) -> np.ndarray:
    """(M, 4, 2) float32 [px] quads refined by ``cornerSubPix`` as ``detectMarkers`` does with
    ``CORNER_REFINE_SUBPIX`` (the half-window of :func:`subpix_window`)."""
    quads = np.array(quads_px, dtype=np.float32).reshape(-1, 4, 2)
    win = subpix_window(quads, cells, params)
    criteria = (
        cv2.TERM_CRITERIA_MAX_ITER | cv2.TERM_CRITERIA_EPS,
        int(params.cornerRefinementMaxIterations),
        float(params.cornerRefinementMinAccuracy),
    )
    for size in np.unique(win):
        sel = np.flatnonzero(win == size)
        pts = np.ascontiguousarray(quads[sel].reshape(-1, 1, 2))
        cv2.cornerSubPix(gray, pts, (int(size), int(size)), (-1, -1), criteria)
        quads[sel] = pts.reshape(-1, 4, 2)
    return quads


def subpix_window(quads_px: np.ndarray, cells: int, params: cv2.aruco.DetectorParameters) -> np.ndarray:
    """(M,) ``cornerSubPix`` half-windows [px] ``detectMarkers`` uses for (M, 4, 2) quads: ``min(
    cornerRefinementWinSize, max(1, round(relativeCornerRefinmentWinSize x cell)))``, the cell being the
    mean side / ``cells`` (float32, as OpenCV computes it)."""
    quads = np.asarray(quads_px, dtype=np.float32).reshape(-1, 4, 2)
    cell = np.linalg.norm(quads - np.roll(quads, -1, axis=1), axis=2).sum(axis=1) / np.float32(4 * cells)
    return np.minimum(
        int(params.cornerRefinementWinSize),
        np.maximum(1, np.rint(np.float32(params.relativeCornerRefinmentWinSize) * cell).astype(int)),
    )


def _side_px(quad: Array) -> float:
    return float(np.mean(np.linalg.norm(quad - np.roll(quad, -1, axis=0), axis=1)))


def _missing_quads(spec: BoardSpec, quads: Array, ids: list[int], shape: tuple[int, ...]) -> list[Array] | None:
    """(4, 2) [px] predicted quads of ``spec``'s markers not in ``ids`` whose centre is in the image, or
    None when fewer than MIN_FOUND of its markers were found."""
    geo = boards.geometry(spec)
    on_board = set(spec.ids)
    mine = [k for k, marker_id in enumerate(ids) if marker_id in on_board]
    if len(mine) < MIN_FOUND:
        return None
    seen = {ids[k] for k in mine}
    missing = [marker_id for marker_id in spec.ids if marker_id not in seen]
    if not missing:
        return []
    obj = np.concatenate([geo.corners_by_id[ids[k]][:, :2] for k in mine])
    H, _ = cv2.findHomography(obj, quads[mine].reshape(-1, 2).astype(np.float64), method=0)
    if H is None:
        return None
    h, w = shape[:2]
    out = []
    for marker_id in missing:
        quad = cv2.perspectiveTransform(geo.corners_by_id[marker_id][None, :, :2], H)[0]
        centre = quad.mean(axis=0)
        if np.all(np.isfinite(quad)) and 0 <= centre[0] < w and 0 <= centre[1] < h and _side_px(quad) < max(w, h):
            out.append(quad)  # (outside the image: not detectable there either)
    return out


def _box(quad: Array, shape: tuple[int, ...]) -> Box:
    """The search region of a (predicted) marker quad [px], clipped to the image."""
    margin = max(_side_px(quad), 16.0) + REGION_MARGIN_PX
    lo = np.floor(np.min(quad, axis=0) - margin)
    hi = np.ceil(np.max(quad, axis=0) + margin)
    h, w = shape[:2]
    return max(int(lo[0]), 0), max(int(lo[1]), 0), min(int(hi[0]), w), min(int(hi[1]), h)


def _merge(boxes: list[Box]) -> list[Box]:
    """Overlapping boxes joined into their bounding boxes until none overlap."""
    out = list(boxes)
    i = 0
    while i < len(out):
        for j in range(i + 1, len(out)):
            a, b = out[i], out[j]
            if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                out[i] = (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))
                del out[j]
                i = -1  # the grown box may now overlap earlier ones: start again
                break
        i += 1
    return out


def _for_crop(
    params: cv2.aruco.DetectorParameters, image_wh: tuple[int, int], crop_shape: tuple[int, ...]
) -> cv2.aruco.DetectorParameters:
    """``params`` for a crop: the perimeter limits (rates of the image's larger side) kept in the
    whole image's pixels (OpenCV truncates rate x side to whole pixels)."""
    out = _copy(params)
    full, crop = max(image_wh), max(crop_shape[:2])
    out.minMarkerPerimeterRate = (int(params.minMarkerPerimeterRate * full) + 0.5) / crop
    out.maxMarkerPerimeterRate = (int(params.maxMarkerPerimeterRate * full) + 0.5) / crop
    return out


def _copy(params: cv2.aruco.DetectorParameters) -> cv2.aruco.DetectorParameters:
    """A copy of ``params`` (OpenCV's Python binding has no copy: every settable field is set)."""
    out = cv2.aruco.DetectorParameters()
    for name in dir(params):
        if not name.startswith("_") and not callable(getattr(params, name)):
            setattr(out, name, getattr(params, name))
    return out
