"""The simulated robot over a REAL roslibpy client (asyncio transport): safety of the command stream."""

import threading
import time

import numpy as np
import pytest
from sim_arm import FAST, MODEL, POSES, Q_START, connect, wait_received

from exocal.errors import RobotLinkError
from exocal.robot.config import JOINT_STATE_TYPE
from exocal.robot.connection import make_ros, stop_reconnecting
from exocal.robot.driver import DriveSettings, PoseDriver

STEP_TOL = 1e-9  # [rad]
FIRST_CMD_TOL = 1e-6  # [rad]
MAX_TICKS_AFTER_DROP = 10  # commands the driver may still hand to the socket while it closes (0.1 s at 100 Hz)


@pytest.mark.slow
def test_stream_starts_at_measured_state_and_never_exceeds_velocity_limit(sim):
    link = connect(sim)
    try:
        drv = PoseDriver(link, MODEL, FAST)
        st = drv.wait_first_state()
        assert np.allclose(st.positions_rad, Q_START, atol=1e-12)
        out = drv.run(list(enumerate(POSES)), auto=True)
    finally:
        link.close()
    rec = wait_received(sim, out.n_commands)
    assert len(rec) == out.n_commands  # every command arrived, none invented
    assert all(c.dropped is None for c in rec)  # the bridge-filled stamp is fresh for the follower
    cmds = np.stack([c.positions_rad for c in rec])
    assert np.max(np.abs(cmds[0] - Q_START)) <= FIRST_CMD_TOL
    steps = np.abs(np.diff(cmds, axis=0)).max(axis=1)  # [rad] per sample at the nominal rate
    assert steps.max() <= FAST.max_velocity_rad_s / FAST.rate_hz + STEP_TOL
    assert np.allclose(cmds[-1], POSES[-1], atol=1e-12)
    assert np.max(np.abs(sim.measured_q() - POSES[-1])) <= FAST.settle_tol_rad
    assert out.reports[-1].error_rad <= FAST.settle_tol_rad


@pytest.mark.slow
def test_dropped_connection_mid_segment_stops_publishing(sim):
    slow = DriveSettings(max_velocity_rad_s=0.5, min_duration_s=1.5, rate_hz=100.0)
    link = connect(sim)
    seen = {}

    def drop():
        sim.drop_connections()
        seen["t"] = time.monotonic()
        seen["n"] = len(sim.received())

    timer = threading.Timer(0.4, drop)
    try:
        drv = PoseDriver(link, MODEL, slow)
        drv.wait_first_state()
        timer.start()
        with pytest.raises(RobotLinkError, match="pose 0: lost"):
            drv.run(list(enumerate(POSES)), auto=True)
        n_sent = drv.n_commands
        timer.join(5.0)
    finally:
        timer.cancel()
        link.close()
    assert 10 < seen["n"] < 150  # the drop really happened mid-segment (1.5 s = 150 samples)
    time.sleep(1.5)  # longer than roslibpy's first reconnect delay: nothing may be replayed
    rec = sim.received()
    assert len(rec) == seen["n"]
    assert all(c.recv_s <= seen["t"] for c in rec)
    # the driver stopped right away: within the close handshake, <= 0.1 s of ticks (those never reached the follower)
    assert n_sent <= seen["n"] + MAX_TICKS_AFTER_DROP
    assert sim.n_connections == 0


def test_stale_state_stops_publishing(sim):
    slow = DriveSettings(max_velocity_rad_s=0.5, min_duration_s=1.0, rate_hz=100.0)
    link = connect(sim, stale_s=0.15)
    try:
        drv = PoseDriver(link, MODEL, slow)
        drv.wait_first_state()
        threading.Timer(0.3, lambda: setattr(sim, "publish_state", False)).start()
        with pytest.raises(RobotLinkError, match=r"pose 0: measured joint state is stale"):
            drv.run(list(enumerate(POSES)), auto=True)
        n = len(sim.received())
    finally:
        link.close()
    assert n < 100  # stopped long before the 1 s segment ended


def test_follower_drops_old_stamps_and_short_commands(sim):
    import roslibpy

    # a raw rosbridge client (not RosbridgeLink, which only sends well-formed commands)
    ros = make_ros("127.0.0.1", sim.port, "asyncio")
    ros.run(timeout=5.0)
    try:
        topic = roslibpy.Topic(ros, sim.command_topic, JOINT_STATE_TYPE)
        topic.advertise()
        old = {"header": {"stamp": {"secs": 0, "nsecs": 0}, "frame_id": ""}, "name": [], "position": Q_START.tolist()}
        topic.publish(roslibpy.Message(old))
        topic.publish(roslibpy.Message({"header": {"frame_id": ""}, "name": [], "position": [0.0] * 3}))
        t0 = time.monotonic()
        while len(sim.received()) < 2 and time.monotonic() - t0 < 2.0:
            time.sleep(0.01)
        topic.unadvertise()
    finally:
        stop_reconnecting(ros)
        ros.close(timeout=2.0)
    rec = sim.received()
    assert "older than 0.5 s" in (rec[0].dropped or "")
    assert "position[0:7]" in (rec[1].dropped or "")
    assert np.allclose(sim.measured_q(), Q_START)


def test_latched_topic_reaches_late_subscribers_while_its_publisher_is_connected(sim):
    import roslibpy

    sim.publish_tf = False  # only the relayed /tf_static, not the simulated arm's own tree

    def client():
        ros = roslibpy.Ros(host="127.0.0.1", port=sim.port, transport="asyncio")
        ros.run(timeout=5.0)
        return ros

    pub_ros = client()
    pub = roslibpy.Topic(pub_ros, "/tf_static", "tf2_msgs/TFMessage", latch=True)
    pub.advertise()
    pub.publish(roslibpy.Message({"transforms": [{"child_frame_id": "cam"}]}))
    assert wait_for(lambda: len(sim.published) == 1)
    got = []
    sub_ros = client()
    try:
        sub = roslibpy.Topic(sub_ros, "/tf_static", "tf2_msgs/TFMessage")
        sub.subscribe(got.append)
        assert wait_for(lambda: len(got) == 1)
        assert got[0]["transforms"][0]["child_frame_id"] == "cam"
        pub_ros.close()  # the publisher leaves: a new subscriber gets nothing
        late = []
        assert wait_for(lambda: sim.n_connections == 1)
        sub2 = roslibpy.Topic(sub_ros, "/tf_static", "tf2_msgs/TFMessage")
        sub2.subscribe(late.append)
        time.sleep(0.3)
        assert late == []
    finally:
        sub_ros.close()


def wait_for(pred, timeout_s=5.0):
    t0 = time.monotonic()
    while not pred() and time.monotonic() - t0 < timeout_s:
        time.sleep(0.01)
    return pred()
