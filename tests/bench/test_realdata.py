"""The real-data benchmark scores held-out frames the way exocal predicts them (bench/realdata.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # the benchmark lives in bench/, beside the package

from bench import realdata  # noqa: E402
from exocal import boards  # noqa: E402
from exocal.handeye.marker_scale import rescale_markers  # noqa: E402
from exocal.vision.detect import BoardObservation  # noqa: E402


def _grid_observation() -> BoardObservation:
    spec = boards.load_board("even-larger-4x4")
    geo = boards.geometry(spec)
    return BoardObservation(spec, geo.point_ids, geo.points, np.zeros((len(geo.points), 2)))


def test_board_points_carry_the_measured_marker_size_and_the_print_scale() -> None:
    o = _grid_observation()
    fit = realdata.Fit(np.eye(4), np.eye(4), np.eye(3), np.zeros(5), board_scale=1.004, marker_scale=0.98)
    X = realdata.board_points(o, fit)
    # as exocal.handeye.result.board_points predicts a calibration's corners: markers about their centres, then
    # the whole board (the old scorer used the spec marker size: held-out RMS 1.82 px vs the solve's own 1.73 px)
    np.testing.assert_allclose(X, 1.004 * rescale_markers(o.object_points_m, 0.98), rtol=0, atol=1e-15)
    assert not np.allclose(X, 1.004 * o.object_points_m)
    plain = realdata.Fit(np.eye(4), np.eye(4), np.eye(3), np.zeros(5), board_scale=1.004)
    np.testing.assert_allclose(realdata.board_points(o, plain), 1.004 * o.object_points_m, rtol=0, atol=1e-15)
