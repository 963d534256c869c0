"""Coverage accumulation: image cells and tilt bins, pure values."""

from __future__ import annotations

import numpy as np

from exocal.geometry import se3
from exocal.preview.coverage import IMAGE_GRID, TILT_EDGES_DEG, Coverage, image_cells, tilt_bin
from exocal.preview.stats import FrameStats

SIZE = (800, 600)


def stats(points_px: np.ndarray, tilt_x: float | None, tilt_y: float | None) -> FrameStats:
    T = None if tilt_x is None else se3.make_T(np.eye(3), [0.0, 0.0, 0.5])
    return FrameStats(SIZE, 1, 40.0, 0.5, 0.2, tilt_x, tilt_y, T, np.asarray(points_px, dtype=np.float64))


def test_image_cells_are_distinct_and_clipped() -> None:
    pts = np.array([[1.0, 1.0], [2.0, 2.0], [799.0, 599.0], [-5.0, 10.0], [900.0, 10.0]])
    r, c = image_cells(pts, SIZE)
    assert sorted(zip(r.tolist(), c.tolist(), strict=True)) == [(0, 0), (IMAGE_GRID[0] - 1, IMAGE_GRID[1] - 1)]


def test_tilt_bins_edges_and_outside() -> None:
    assert tilt_bin(0.0) == 4  # the centre bin (-5, 5)
    assert tilt_bin(-60.0) == 0 and tilt_bin(60.0) == len(TILT_EDGES_DEG) - 2
    assert tilt_bin(61.0) is None and tilt_bin(-75.0) is None


def test_add_is_pure_and_counts_frames() -> None:
    c0 = Coverage()
    f1 = stats([[10.0, 10.0], [790.0, 590.0]], 20.0, -20.0)
    c1 = c0.add(f1)
    assert c0.image_counts.sum() == 0 and c0.summary().frames == 0  # unchanged
    c2 = c1.add(f1).add(stats([[400.0, 300.0]], -20.0, 20.0))
    s = c2.summary()
    assert s.frames == 3 and s.image_cells == 3 and s.tilt_bins == 2
    assert c2.image_counts[0, 0] == 2
    assert s.tilt_x_range_deg == (-20.0, 20.0) and s.tilt_y_range_deg == (-20.0, 20.0)
    assert "image" in s.hint  # 3 of 48 cells: move the board around
    assert "tilt" not in s.hint  # both axes seen both ways beyond 15 deg


def test_frames_without_a_pose_do_not_count() -> None:
    c = Coverage().add(stats(np.zeros((0, 2)), None, None))
    assert c.summary().frames == 0 and c.summary().hint == "show the board to the camera"


def test_full_spread_says_good() -> None:
    c = Coverage()
    xs = np.linspace(5, 795, 8)
    ys = np.linspace(5, 595, 6)
    grid = np.array([[x, y] for x in xs for y in ys])
    for tx, ty in [(-30.0, 0.0), (30.0, 0.0), (0.0, -30.0), (0.0, 30.0)]:
        c = c.add(stats(grid, tx, ty))
    s = c.summary()
    assert s.image_fraction == 1.0 and s.hint.startswith("good spread")
