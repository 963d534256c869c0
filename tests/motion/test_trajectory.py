"""Velocity-limited minimum-jerk segments: limits, endpoints, zero end velocity, duration rule."""

import numpy as np
import pytest

from exocal.errors import ExocalError
from exocal.motion import trajectory

REL_TOL = 1e-9  # float slack on the speed limit


def fd_speed(seg: trajectory.Segment) -> np.ndarray:
    """(N-1, n) [rad/s] finite-difference speeds between consecutive samples."""
    return np.abs(np.diff(seg.positions_rad, axis=0)) / np.diff(seg.times_s)[:, None]


@pytest.mark.parametrize("seed", range(5))
def test_speed_never_exceeds_limit_and_endpoints_are_exact(seed):
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-2, 2, 7)
    q1 = rng.uniform(-2, 2, 7)
    vmax = rng.uniform(0.1, 2.0)
    seg = trajectory.plan_segment(q0, q1, max_velocity_rad_s=vmax, min_duration_s=0.0, rate_hz=100.0)
    assert np.array_equal(seg.positions_rad[0], q0)
    assert np.array_equal(seg.positions_rad[-1], q1)
    speed = fd_speed(seg)
    assert speed.max() <= vmax * (1 + REL_TOL)
    # not needlessly slow: the fastest joint reaches at least 95 % of the limit at mid-segment
    assert speed.max() >= 0.95 * vmax
    assert seg.peak_velocity_rad_s <= vmax * (1 + REL_TOL)


def test_zero_velocity_at_both_ends():
    q0, q1 = np.zeros(7), np.full(7, 1.0)
    seg = trajectory.plan_segment(q0, q1, max_velocity_rad_s=0.5, min_duration_s=0.0, rate_hz=200.0)
    speed = fd_speed(seg)
    mid = speed.max()
    # first/last steps are O(dt^3) of a minimum-jerk profile: far below the mid-segment speed
    assert speed[0].max() < 1e-3 * mid
    assert speed[-1].max() < 1e-3 * mid
    # ds/dtau of the blend by central differences: zero at both ends, PEAK_FACTOR at the middle
    h = 1e-6
    rate = [(trajectory.min_jerk(t + h) - trajectory.min_jerk(t - h)) / (2 * h) for t in (h, 0.5, 1.0 - h)]
    assert abs(rate[0]) < 1e-9 and abs(rate[2]) < 1e-9
    assert rate[1] == pytest.approx(trajectory.PEAK_FACTOR, rel=1e-8)


def test_duration_rule_and_sampling_rate():
    q0, q1 = np.zeros(3), np.array([0.6, -0.3, 0.1])
    vmax, rate = 0.3, 100.0
    seg = trajectory.plan_segment(q0, q1, max_velocity_rad_s=vmax, min_duration_s=1.0, rate_hz=rate)
    expected = trajectory.PEAK_FACTOR * 0.6 / vmax  # 3.75 s > 1 s minimum
    assert expected <= seg.duration_s < expected + 1.0 / rate
    assert np.allclose(np.diff(seg.times_s), 1.0 / rate)
    short = trajectory.plan_segment(q0, q1 * 0.01, max_velocity_rad_s=vmax, min_duration_s=1.0, rate_hz=rate)
    assert short.duration_s == pytest.approx(1.0)
    assert len(short.times_s) == 101


def test_no_motion_still_gives_a_valid_segment():
    q = np.array([0.1, 0.2])
    seg = trajectory.plan_segment(q, q, max_velocity_rad_s=0.3, min_duration_s=0.0, rate_hz=50.0)
    assert np.allclose(seg.positions_rad, q)
    assert len(seg.times_s) == 2


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"max_velocity_rad_s": 0.0}, "`max_velocity_rad_s`"),
        ({"max_velocity_rad_s": float("nan")}, "`max_velocity_rad_s`"),
        ({"min_duration_s": -1.0}, "`min_duration_s`"),
        ({"rate_hz": 10.0}, "`rate_hz`"),
    ],
)
def test_bad_settings_are_refused(kwargs, word):
    with pytest.raises(ExocalError, match=word):
        trajectory.plan_segment(np.zeros(7), np.ones(7), **kwargs)


def test_mismatched_joint_counts_are_refused():
    with pytest.raises(ExocalError, match="7 joints but target has 6"):
        trajectory.plan_segment(np.zeros(7), np.ones(6))
