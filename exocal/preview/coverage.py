"""Where in the image and at which tilt the board has been seen so far (what pose diversity needs).

Two count maps, both pure values (``add`` returns a new :class:`Coverage`):

* ``image_counts`` (rows, cols): frames whose detected corners touched each image cell;
* ``tilt_counts`` (bins, bins): frames per (tilt about camera x, tilt about camera y) bin,
  ``TILT_EDGES_DEG`` wide; the centre bins are a board facing the camera squarely.

A hand-eye solve needs the board (and so the corners) spread over the image and rotations
about more than one axis: the summary counts the covered cells and tilt bins, and the
tilt range reached on each axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exocal.geometry.se3 import Array
from exocal.preview.stats import FrameStats

IMAGE_GRID = (6, 8)  # (rows, cols)
#: Bin edges of each tilt axis [deg]; beyond +-60 deg detection is unreliable anyway.
TILT_EDGES_DEG = np.array([-60.0, -45.0, -30.0, -15.0, -5.0, 5.0, 15.0, 30.0, 45.0, 60.0])
#: A tilt axis counts as exercised once the board was seen this far from square, both ways [deg].
GOOD_TILT_DEG = 15.0


@dataclass(frozen=True)
class CoverageSummary:
    frames: int  # frames with a pose
    image_cells: int  # covered image cells
    image_cells_total: int
    tilt_bins: int  # covered tilt bins
    tilt_x_range_deg: tuple[float, float] | None  # (min, max) tilt about camera x seen
    tilt_y_range_deg: tuple[float, float] | None

    @property
    def image_fraction(self) -> float:
        return self.image_cells / self.image_cells_total

    @property
    def hint(self) -> str:
        """What to do next for pose diversity (one line)."""
        if self.frames == 0:
            return "show the board to the camera"
        todo = []
        if self.image_fraction < 0.5:
            todo.append("move the board towards the uncovered parts of the image")
        for name, rng in (("up/down", self.tilt_x_range_deg), ("left/right", self.tilt_y_range_deg)):
            if rng is None or rng[0] > -GOOD_TILT_DEG or rng[1] < GOOD_TILT_DEG:
                todo.append(f"tilt {name} both ways (>= {GOOD_TILT_DEG:g} deg)")
        return "; ".join(todo) if todo else "good spread: image and both tilt axes covered"

    def as_dict(self) -> dict[str, object]:
        return {
            "frames": self.frames,
            "image_cells": self.image_cells,
            "image_cells_total": self.image_cells_total,
            "image_fraction": round(self.image_fraction, 3),
            "tilt_bins": self.tilt_bins,
            "tilt_x_range_deg": None if self.tilt_x_range_deg is None else [round(v, 1) for v in self.tilt_x_range_deg],
            "tilt_y_range_deg": None if self.tilt_y_range_deg is None else [round(v, 1) for v in self.tilt_y_range_deg],
            "hint": self.hint,
        }


def _empty_image() -> Array:
    return np.zeros(IMAGE_GRID, dtype=np.int64)


def _empty_tilt() -> Array:
    n = len(TILT_EDGES_DEG) - 1
    return np.zeros((n, n), dtype=np.int64)


@dataclass(frozen=True)
class Coverage:
    image_counts: Array = field(default_factory=_empty_image)  # (rows, cols) frames per image cell
    tilt_counts: Array = field(default_factory=_empty_tilt)  # (bins_x, bins_y) frames per tilt bin
    tilts_deg: tuple[tuple[float, float], ...] = ()  # every (tilt_x, tilt_y) seen [deg]

    def add(self, stats: FrameStats) -> Coverage:
        """This coverage plus one frame (unchanged when the frame has no pose)."""
        if stats.T_board_in_cam is None or stats.tilt_x_deg is None or stats.tilt_y_deg is None:
            return self
        image = self.image_counts.copy()
        image[image_cells(stats.image_points_px, stats.image_size)] += 1
        tilt = self.tilt_counts.copy()
        bx, by = tilt_bin(stats.tilt_x_deg), tilt_bin(stats.tilt_y_deg)
        if bx is not None and by is not None:
            tilt[bx, by] += 1
        return Coverage(image, tilt, (*self.tilts_deg, (stats.tilt_x_deg, stats.tilt_y_deg)))

    def summary(self) -> CoverageSummary:
        t = np.asarray(self.tilts_deg, dtype=np.float64).reshape(-1, 2)
        rx = (float(t[:, 0].min()), float(t[:, 0].max())) if len(t) else None
        ry = (float(t[:, 1].min()), float(t[:, 1].max())) if len(t) else None
        return CoverageSummary(
            len(t),
            int((self.image_counts > 0).sum()),
            int(self.image_counts.size),
            int((self.tilt_counts > 0).sum()),
            rx,
            ry,
        )


def image_cells(points_px: Array, image_size: tuple[int, int]) -> tuple[Array, Array]:
    """(row indices, col indices) of the distinct ``IMAGE_GRID`` cells the (N, 2) [px] points fall in."""
    p = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
    w, h = image_size
    rows, cols = IMAGE_GRID
    inside = (p[:, 0] >= 0) & (p[:, 0] < w) & (p[:, 1] >= 0) & (p[:, 1] < h)
    p = p[inside]
    c = np.minimum((p[:, 0] * cols / w).astype(np.int64), cols - 1)
    r = np.minimum((p[:, 1] * rows / h).astype(np.int64), rows - 1)
    cells = np.unique(r * cols + c)
    return cells // cols, cells % cols


def tilt_bin(tilt_deg: float) -> int | None:
    """Index of the ``TILT_EDGES_DEG`` bin holding ``tilt_deg``, None outside [-60, 60] deg."""
    if not TILT_EDGES_DEG[0] <= tilt_deg <= TILT_EDGES_DEG[-1]:
        return None
    return min(int(np.searchsorted(TILT_EDGES_DEG, tilt_deg, side="right")) - 1, len(TILT_EDGES_DEG) - 2)
