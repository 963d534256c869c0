"""Mean-image pooling: corners re-fitted on the average of a static scene's frames.

Pooling corners (one PnP on the union of many frames' corners) averages the sensor noise
of the corners, but not the corner detector's response to that noise: edge-fit corners are
biased by noise itself (the flat parts of a noisy edge profile are not flat), by the same
amount in every frame. That bias does not shrink with more frames; in the YAM sim it grew in
proportion to the noise (0.14 mm of camera position at 2.5 DN, 0.68 mm at 12 DN). Averaging
the frames' pixels first divides the noise, and so that bias, by ``sqrt(n)`` before any corner
is fitted.
In the YAM sim (bench/bench_pool.py) this is the difference between pooling not helping at
all and pooling beating the median single frame by ~2x.

Each frame keeps a small grey :class:`Patch` around its board. The pooled frames' patches
are averaged over their common rectangle, only over frames whose corners agree with the
reference frame's (a camera or board that moved between frames would blur the mean), and
the reference frame's markers are re-fitted on the mean (:func:`exocal.corners.refine_corners`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exocal import boards
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec
from exocal.vision import charuco, saddle
from exocal.vision import corners as edge_corners

#: Margin [px] kept around a board's corners in each frame's patch (profiles reach ~3 px out).
PATCH_MARGIN_PX = 12
#: A frame joins the mean only when its corners are within this [px] (median) of the reference's,
#: over at least MIN_COMMON_FRACTION of the reference's corners.
MAX_CORNER_MOVE_PX = 0.5
MIN_COMMON_FRACTION = 0.5


@dataclass(frozen=True)
class Patch:
    """A grey crop of one frame around one board, and what refitting its corners needs."""

    origin_px: tuple[int, int]  # (x0, y0): full-image pixel of the patch's [0, 0]
    gray: np.ndarray  # (h, w) uint8
    board: BoardSpec

    @property
    def cells(self) -> int:
        """Marker side in bits including the border (6x6 dictionary: 8)."""
        return int(boards.get_dictionary(self.board.dictionary).markerSize) + 2

    @property
    def gap_fraction(self) -> float:
        """Marker separation (ChArUco: white margin in the square) / marker length."""
        return boards.gap_m(self.board) / self.board.marker_length_m


def crop_patch(gray: np.ndarray, image_points_px: Array, board: BoardSpec, margin_px: int = PATCH_MARGIN_PX) -> Patch:
    """The (H, W) grey image cropped to the (N, 2) [px] corners' bounding box plus ``margin_px``."""
    pts = np.asarray(image_points_px, dtype=np.float64).reshape(-1, 2)
    h, w = gray.shape[:2]
    x0 = max(int(np.floor(pts[:, 0].min())) - margin_px, 0)
    y0 = max(int(np.floor(pts[:, 1].min())) - margin_px, 0)
    x1 = min(int(np.ceil(pts[:, 0].max())) + margin_px + 1, w)
    y1 = min(int(np.ceil(pts[:, 1].max())) + margin_px + 1, h)
    return Patch((x0, y0), np.ascontiguousarray(gray[y0:y1, x0:x1]), board)


@dataclass(frozen=True)
class MeanImageCorners:
    corner_keys: np.ndarray  # (N,) int: marker_id * 4 + corner index
    image_points_px: Array  # (N, 2) [px] full-image coordinates, fitted on the mean image
    n_frames: int  # frames averaged
    labels: list[str]  # their labels
    mean_gray: np.ndarray  # (h, w) float32: the mean image over the frames' common rectangle
    origin_px: tuple[int, int]  # full-image pixel of mean_gray's [0, 0]


def _median_move_px(keys_a: np.ndarray, pts_a: Array, keys_b: np.ndarray, pts_b: Array) -> float:
    """Median distance [px] of the corners ``b`` shares with ``a``; inf when it shares too few."""
    common, ia, ib = np.intersect1d(keys_a, keys_b, return_indices=True)
    if len(common) == 0 or len(common) < MIN_COMMON_FRACTION * len(keys_a):
        return float("inf")
    return float(np.median(np.linalg.norm(pts_a[ia] - pts_b[ib], axis=1)))


def mean_image_corners(
    labels: Sequence[str],
    corner_keys: Sequence[np.ndarray],
    image_points_px: Sequence[Array],
    patches: Sequence[Patch],
) -> MeanImageCorners | None:
    """Corners of the reference frame (the one with the most corners, first on ties) re-fitted on the
    mean of the agreeing frames' patches; None when fewer than two frames agree or nothing fits."""
    n = len(patches)
    if n < 2 or not (len(labels) == len(corner_keys) == len(image_points_px) == n):
        return None
    ref = int(np.argmax([len(k) for k in corner_keys]))
    ref_keys = np.asarray(corner_keys[ref])
    ref_pts = np.asarray(image_points_px[ref], dtype=np.float64).reshape(-1, 2)
    charuco = patches[ref].board.kind == "charuco"
    if (len(ref_keys) % 4 and not charuco) or len(ref_keys) == 0:
        return None
    use = [
        i
        for i in range(n)
        if _median_move_px(ref_keys, ref_pts, np.asarray(corner_keys[i]), np.asarray(image_points_px[i]).reshape(-1, 2))
        <= MAX_CORNER_MOVE_PX
    ]
    if len(use) < 2:
        return None
    x0 = max(patches[i].origin_px[0] for i in use)
    y0 = max(patches[i].origin_px[1] for i in use)
    x1 = min(patches[i].origin_px[0] + patches[i].gray.shape[1] for i in use)
    y1 = min(patches[i].origin_px[1] + patches[i].gray.shape[0] for i in use)
    inner = edge_corners.MAX_HALF_PX + 2
    if (
        ref_pts[:, 0].min() - inner < x0
        or ref_pts[:, 1].min() - inner < y0
        or ref_pts[:, 0].max() + inner > x1 - 1
        or ref_pts[:, 1].max() + inner > y1 - 1
    ):
        return None
    acc = np.zeros((y1 - y0, x1 - x0), dtype=np.float64)
    for i in use:
        ox, oy = patches[i].origin_px
        acc += patches[i].gray[y0 - oy : y1 - oy, x0 - ox : x1 - ox]
    mean = (acc / len(use)).astype(np.float32)
    p = patches[ref]
    if charuco:
        refit, keep = _saddle_refit(mean, ref_pts - np.array([x0, y0], dtype=np.float64), p.board)
    else:
        start = ref_pts.reshape(-1, 4, 2) - np.array([x0, y0], dtype=np.float64)
        quads, ok = edge_corners.refine_corners(mean, start, p.cells, p.gap_fraction)
        refit, keep = quads.reshape(-1, 2), np.repeat(ok, 4)
    if not keep.any():
        return None
    pts = refit[keep] + np.array([x0, y0], dtype=np.float64)
    return MeanImageCorners(ref_keys[keep], pts, len(use), [labels[i] for i in use], mean, (x0, y0))


def _saddle_refit(mean: np.ndarray, start_px: Array, board: BoardSpec) -> tuple[Array, np.ndarray]:
    """ChArUco chessboard corners (N, 2) [px] re-fitted on the mean image (saddle points), and which were.

    The window is the one :mod:`exocal.vision.charuco` uses, from the corners' own spacing (one square)."""
    pts = np.asarray(start_px, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 2:
        return pts, np.zeros(len(pts), dtype=bool)
    gaps = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
    np.fill_diagonal(gaps, np.inf)
    square_px = float(np.median(gaps.min(axis=1)))
    margin_px = square_px * boards.gap_m(board) / float(board.square_length_m or 1.0)
    half = float(np.clip(charuco.WINDOW_FRACTION * margin_px, charuco.MIN_WINDOW_PX, charuco.MAX_WINDOW_PX))
    return saddle.refine_saddles(mean, pts, half)
