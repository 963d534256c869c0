"""The simulated follower: which commands it applies, its first-order lag, the time-scaled driver timing."""

import numpy as np
import pytest
from sim_arm import FAST, POSES, Q_START

from exocal.errors import RobotLinkError
from exocal.robot.sim_follower import (
    FOLLOWER_MAX_AGE_S,
    SimFollower,
    joint_state_message,
    received_command,
    rehearsal_settings,
)

WALL_S = 1_700_000_000.25  # [s] a wall-clock reading


def stamp(wall_s):
    return {"secs": int(wall_s), "nsecs": round((wall_s % 1) * 1e9)}


def test_time_scale_speeds_up_the_follower_and_the_driver_settings():
    slow, fast = SimFollower(Q_START, 0.1, 1.0, t0_s=0.0), SimFollower(Q_START, 0.1, 10.0, t0_s=0.0)
    for f in (slow, fast):
        f.target_rad = POSES[0].copy()
        f.advance(0.1)  # 0.1 s of wall time
    err_slow = np.abs(slow.q_rad - POSES[0]).max() / np.abs(Q_START - POSES[0]).max()
    err_fast = np.abs(fast.q_rad - POSES[0]).max() / np.abs(Q_START - POSES[0]).max()
    assert err_slow == pytest.approx(np.exp(-1.0), rel=1e-9) and err_fast == pytest.approx(np.exp(-10.0), rel=1e-9)
    s = rehearsal_settings(FAST, 4.0)
    assert s.max_velocity_rad_s == 4 * FAST.max_velocity_rad_s and s.min_duration_s == FAST.min_duration_s / 4
    assert s.rate_hz == FAST.rate_hz
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(RobotLinkError, match="`time_scale`: expected a positive factor"):
            rehearsal_settings(FAST, bad)
        with pytest.raises(RobotLinkError, match="`time_scale`: expected a positive factor"):
            SimFollower(Q_START, 0.1, bad, t0_s=0.0)


def test_zero_lag_reaches_the_target_at_once():
    f = SimFollower(Q_START, 0.0, 1.0, t0_s=0.0)
    f.apply(received_command({"position": POSES[1].tolist()}, 7, 0.5, WALL_S))
    assert np.array_equal(f.q_rad, Q_START)  # advanced to the receive time before the new target
    f.advance(0.5)
    assert np.allclose(f.q_rad, POSES[1], rtol=0, atol=1e-12)


def test_fresh_and_unstamped_commands_are_applied_in_order():
    f = SimFollower(Q_START, 0.05, 1.0, t0_s=0.0)
    unstamped = received_command({"position": [*POSES[0].tolist(), 9.0]}, 7, 1.0, WALL_S)
    fresh = received_command({"header": {"stamp": stamp(WALL_S - 0.4)}, "position": POSES[1].tolist()}, 7, 2.0, WALL_S)
    for c in (unstamped, fresh):
        f.apply(c)
    assert unstamped.dropped is None and np.array_equal(unstamped.positions_rad, POSES[0])  # position[0:7] only
    assert fresh.dropped is None and np.array_equal(f.target_rad, POSES[1])
    assert [c.recv_s for c in f.commands] == [1.0, 2.0]


def test_old_stamps_and_short_commands_are_dropped_and_keep_the_target():
    f = SimFollower(Q_START, 0.05, 1.0, t0_s=0.0)
    old_ros2 = {"header": {"stamp": {"sec": int(WALL_S) - 1, "nanosec": 0}}, "position": POSES[0].tolist()}
    old = received_command(old_ros2, 7, 1.0, WALL_S)
    short = received_command({"position": [0.0] * 3}, 7, 2.0, WALL_S)
    for c in (old, short):
        f.apply(c)
    assert f"older than {FOLLOWER_MAX_AGE_S} s" in (old.dropped or "")
    assert short.dropped == "3 positions, the follower copies position[0:7]"
    assert np.array_equal(f.target_rad, Q_START) and len(f.commands) == 2


def test_joint_state_message_is_stamped_with_the_wall_clock():
    msg = joint_state_message(("a", "b"), np.array([0.5, -1.0]), WALL_S)
    assert msg["header"]["stamp"] == {"secs": int(WALL_S), "nsecs": 250_000_000}
    assert msg["name"] == ["a", "b"] and msg["position"] == [0.5, -1.0]
