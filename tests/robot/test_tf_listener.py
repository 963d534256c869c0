"""TfPoseSource: still / fresh gating with a fake clock, and the simulated arm's TF tree over real roslibpy."""

from __future__ import annotations

import time

import numpy as np
import pytest
from sim_arm import MODEL, Q_START

from exocal.errors import RobotLinkError
from exocal.geometry import se3
from exocal.geometry.tf_tree import StampedTransform
from exocal.robot.sim_tf import hand_frame, moving_edges, static_edges, tf_message
from exocal.robot.tf_listener import TfPoseSource, TfSettings, parse_tf_message

TF_FK_TOL = 1e-12  # TF chain (JSON floats, quaternions) vs FK [m] and rotation entries
SETTINGS = TfSettings(parent="world", child="panda_hand", stale_s=0.5, still_window_s=0.2, timeout_s=0.5)


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


def _source(clock: FakeClock, **kw) -> TfPoseSource:
    s = TfSettings(**{**SETTINGS.__dict__, **kw})
    return TfPoseSource(s, clock=clock, sleep=clock.sleep)


def _feed(src: TfPoseSource, clock: FakeClock, q: np.ndarray, stamp_s: float, dt: float = 0.01) -> None:
    src.on_tf(tf_message(moving_edges(MODEL, q, stamp_s)))
    clock.t += dt


def test_sim_tf_tree_is_the_fk():
    rng = np.random.default_rng(18)
    for _ in range(20):
        q = rng.uniform(MODEL.lower_rad, MODEL.upper_rad)
        clock = FakeClock()
        src = _source(clock)
        src.on_tf(tf_message(static_edges(MODEL), 5.0), static=True)
        src.on_tf(tf_message(moving_edges(MODEL, q, 1234.5)))
        sample = src.latest()
        assert sample is not None
        np.testing.assert_allclose(sample.pose.T_child_in_parent, MODEL.T_hand_in_world(q), atol=TF_FK_TOL)
        assert sample.pose.stamp_s == pytest.approx(1234.5, abs=1e-6)  # statics do not age the chain
        assert sample.pose.chain[0] == "world" and sample.pose.chain[-1] == hand_frame(MODEL)


def test_pose_only_when_still_and_fresh():
    clock = FakeClock()
    src = _source(clock)
    src.on_tf(tf_message(static_edges(MODEL)), static=True)
    with pytest.raises(RobotLinkError, match="no TF 'world' -> 'panda_hand'"):
        src.pose_when_still(0.0, "frame 3")
    wall = 5000.0
    for k in range(30):  # moving: 0.01 rad per 10 ms on joint 1
        _feed(src, clock, Q_START + np.array([0.01 * k, 0, 0, 0, 0, 0, 0]), wall)
    pose, why = src.still_pose(wall)
    assert pose is None and "the hand moved" in why
    for _ in range(25):  # still for 0.25 s
        _feed(src, clock, Q_START, wall)
    pose, why = src.still_pose(wall)
    assert pose is not None, why
    np.testing.assert_allclose(pose.T_child_in_parent, MODEL.T_hand_in_world(Q_START), atol=TF_FK_TOL)
    # a stamp far from the frame time: not fresh (clocks apart)
    pose, why = src.still_pose(wall + 2.0)
    assert pose is None and "clocks synchronised" in why
    # the /tf stream stops: stale
    clock.t += 0.6
    with pytest.raises(RobotLinkError, match="is stale"):
        src.pose_when_still(wall, "frame 3")


def test_waits_for_stillness_then_times_out():
    clock = FakeClock()
    src = _source(clock, stale_s=5.0)
    src.on_tf(tf_message(static_edges(MODEL)), static=True)
    _feed(src, clock, Q_START, 1.0)
    with pytest.raises(RobotLinkError, match=r"frame 7: no still, fresh TF .* within 0.5 s: less than 0.20 s"):
        src.pose_when_still(1.0, "frame 7")  # a single pose, no more /tf: never a full still window


def test_parse_errors_and_ros2_stamps():
    msg = tf_message([StampedTransform("a", "b", se3.make_T(np.eye(3), [1, 2, 3]), None)])
    msg["transforms"][0]["header"]["stamp"] = {"sec": 7, "nanosec": 500_000_000}
    (tf,) = parse_tf_message(msg, static=False)
    assert (tf.parent, tf.child, tf.stamp_s) == ("a", "b", 7.5)
    with pytest.raises(ValueError, match=r"transforms\[0\]"):
        parse_tf_message({"transforms": [{"header": {}}]}, static=False)
    src = _source(FakeClock())
    src.on_tf({"transforms": [{"header": {}}]})
    assert src.latest() is None and src._error is not None


@pytest.mark.slow
def test_tf_from_the_sim_bridge_over_roslibpy(sim):
    src = TfPoseSource(TfSettings("world", "panda_hand", timeout_s=3.0), host="127.0.0.1", port=sim.port)
    src.connect(5.0)
    try:
        src.wait_for_pose(5.0)
        T = src.T_hand_in_world(time.time(), "frame 0")
        np.testing.assert_allclose(T, MODEL.T_hand_in_world(sim.measured_q()), atol=TF_FK_TOL)
        sim.publish_tf = False
        with pytest.raises(RobotLinkError, match="is stale"):
            src.pose_when_still(time.time() + 1.0, "frame 1")
    finally:
        src.close()
