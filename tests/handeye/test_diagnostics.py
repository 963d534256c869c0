"""diagnostics: degenerate motion, outlier threshold, consecutive runs, board print-scale warning."""

from __future__ import annotations

import numpy as np

from exocal.geometry import se3
from exocal.handeye import diagnostics

MARKER_M = 0.03262969588550984  # even-larger-4x4 marker edge [m]


def _poses(rotvecs: list[list[float]]) -> list[np.ndarray]:
    return [se3.make_T(se3.rotvec_to_R(rv), [0.1 * k, 0.0, 0.5]) for k, rv in enumerate(rotvecs)]


def test_good_motion_has_no_warning() -> None:
    rng = np.random.default_rng(0)
    rvs = [list(rng.normal(size=3) / np.sqrt(3) * np.radians(40)) for _ in range(12)]
    rep = diagnostics.motion_report(_poses(rvs))
    assert rep.max_rotation_deg > diagnostics.MIN_ROTATION_SPREAD_DEG
    assert rep.axis_ratio > diagnostics.MIN_AXIS_RATIO
    assert rep.warnings() == []


def test_small_rotation_spread_is_flagged_with_the_angle() -> None:
    angles = np.radians([0, 2, 4, 6, 8])
    rvs = [[a, 0.5 * a, -0.3 * a] if k % 2 else [0.2 * a, -a, 0.7 * a] for k, a in enumerate(angles)]
    rep = diagnostics.motion_report(_poses(rvs))
    assert rep.max_rotation_deg < 20.0
    w = " ".join(rep.warnings())
    assert "rotates only" in w
    assert f"{rep.max_rotation_deg:.1f} deg" in w


def test_parallel_axes_name_the_weakest_axis() -> None:
    # rotations about world x and z only: nothing about y
    rvs = [[0, 0, 0]] + [[a, 0, 0] for a in np.radians([20, 40, 60])] + [[0, 0, a] for a in np.radians([25, 50])]
    rep = diagnostics.motion_report(_poses(rvs))
    assert rep.axis_ratio < diagnostics.MIN_AXIS_RATIO  # relative rotations x-then-z leak a little into y
    assert abs(rep.weakest_axis_world[1]) > 0.95
    w = rep.warnings()
    assert any("nearly parallel" in m and "the world y axis" in m for m in w)
    assert not any("rotates only" in m for m in w)  # the spread itself (> 60 deg) is fine


def test_single_axis_motion_is_parallel() -> None:
    rvs = [[0, 0, a] for a in np.radians([0, 15, 30, 45, 60, 75])]
    rep = diagnostics.motion_report(_poses(rvs))
    assert abs(rep.max_rotation_deg - 75.0) < 1e-9
    assert rep.axis_ratio < 1e-9
    assert abs(rep.weakest_axis_world[2]) < 1e-9  # the weak direction is perpendicular to z


def test_outlier_threshold() -> None:
    typical = np.array([0.20, 0.22, 0.19, 0.25, 0.21, 0.18, 0.23, 0.20])
    thr = diagnostics.outlier_threshold_px(np.append(typical, 6.0))
    assert typical.max() < thr < 6.0
    assert diagnostics.outlier_threshold_px(np.full(8, 0.01)) == 1.0  # floor: sub-pixel frames are never outliers
    uniform = np.full(10, 3.0)
    assert diagnostics.outlier_threshold_px(uniform) >= 4.0 * 3.0  # uniformly bad data: nothing singled out


def test_consecutive_runs() -> None:
    assert diagnostics.consecutive_runs([9, 1, 2, 3, 5, 8]) == [(1, 3), (5, 5), (8, 9)]
    assert diagnostics.consecutive_runs([]) == []


def test_board_scale_warning_text() -> None:
    msg = diagnostics.board_scale_warning(0.97, 0.0005, MARKER_M)
    assert msg is not None
    assert "printed at 97.00 %" in msg
    assert f"expected {MARKER_M * 1000:.2f} mm" in msg and "32.63 mm" in msg
    assert "calipers" in msg


def test_board_scale_warning_quiet_cases() -> None:
    assert diagnostics.board_scale_warning(0.97, None, MARKER_M) is None  # scale not estimated
    assert diagnostics.board_scale_warning(0.97, float("nan"), MARKER_M) is None
    assert diagnostics.board_scale_warning(0.99, 0.005, MARKER_M) is None  # within 3 sigma
    assert diagnostics.board_scale_warning(1.002, 1e-6, MARKER_M) is None  # significant but < 0.3 %
    assert diagnostics.board_scale_warning(1.004, 1e-4, MARKER_M) is not None
