"""What detection hands on: all markers of one dictionary in an image, and the part of them one board owns."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec


@dataclass(frozen=True)
class Detection:
    """All markers of one dictionary found in one image."""

    dictionary: str
    ids: np.ndarray  # (M,) int
    corners_px: Array  # (M, 4, 2) [px], ArUco order TL, TR, BR, BL
    n_rejected: int  # candidate quads that did not decode
    image_size: tuple[int, int]  # (width, height) [px]
    n_recovered_refused: int = 0  # markers refineDetectedMarkers added that did not fit their board
    recovered_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # (R,) kept ones
    noise_dn: float | None = None  # estimated image noise [DN, 1 sigma] (None: not estimated)
    smoothed: bool = False  # noisy image: markers searched on a smoothed copy first (exocal.vision.noisy)
    n_regions_searched: int = 0  # noisy image: regions of missing or small markers searched with the defaults

    @property
    def n_recovered(self) -> int:
        """Markers added by refineDetectedMarkers (and consistent with their board)."""
        return len(self.recovered_ids)

    @property
    def median_marker_px(self) -> float | None:
        return median_marker_px(self.corners_px)


@dataclass(frozen=True)
class BoardObservation:
    """The part of a detection that belongs to one board.

    Grid boards: ``ids`` are marker ids, 4 points each (ArUco corner order). ChArUco boards: ``ids``
    are chessboard corner ids, 1 point each; ``marker_ids`` are the markers that located them.
    """

    board: BoardSpec
    ids: np.ndarray  # (M,) int observation ids
    object_points_m: Array  # (points_per_id * M, 3) [m] in the board frame (unscaled spec)
    image_points_px: Array  # (points_per_id * M, 2) [px]
    marker_px: float | None = field(default=None)
    marker_ids: np.ndarray | None = field(default=None)  # ChArUco: (K,) ids of the markers seen
    n_markers_added: int = 0  # of these markers, how many refineDetectedMarkers recovered

    @property
    def n_corners(self) -> int:
        return len(self.image_points_px)

    @property
    def points_per_id(self) -> int:
        return 1 if self.board.kind == "charuco" else 4

    @property
    def n_markers(self) -> int:
        """Markers of the board seen (a grid board's ids; a ChArUco board's ``marker_ids``)."""
        return len(self.ids) if self.marker_ids is None else len(self.marker_ids)

    @property
    def point_keys(self) -> np.ndarray:
        """(N,) int one key per observed point, stable across frames: marker id * 4 + corner (grid),
        chessboard corner id (ChArUco)."""
        ids = np.asarray(self.ids, dtype=np.int64)
        k = self.points_per_id
        if k == 1:
            return ids.copy()
        return np.repeat(ids * k, k) + np.tile(np.arange(k, dtype=np.int64), len(ids))

    def subset(self, keep_ids: np.ndarray) -> BoardObservation:
        """The observation restricted to the (M,) bool mask ``keep_ids`` over :attr:`ids`."""
        keep = np.asarray(keep_ids, dtype=bool)
        points = np.repeat(keep, self.points_per_id)
        return BoardObservation(
            self.board,
            self.ids[keep],
            self.object_points_m[points],
            self.image_points_px[points],
            self.marker_px,
            self.marker_ids,
            self.n_markers_added,
        )


def median_marker_px(corners_px: Array) -> float | None:
    """Median marker edge length [px] over (M, 4, 2) corners, or None when empty."""
    c = np.asarray(corners_px, dtype=np.float64).reshape(-1, 4, 2)
    if len(c) == 0:
        return None
    edges = np.linalg.norm(c - np.roll(c, -1, axis=1), axis=2)
    return float(np.median(edges))
