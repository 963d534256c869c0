"""TrajectoryDriver: FollowJointTrajectory goals (ROS 2 action ops and ROS 1 actionlib topics) to the sim peer."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from sim_arm import FAST, MODEL, POSES, Q_START, link_config

from exocal.errors import RobotLinkError
from exocal.robot.fjt_client import RosbridgeTrajectoryClient, trajectory_goal
from exocal.robot.rosbridge import RosbridgeLink
from exocal.robot.trajectory_driver import TrajectoryDriver

FAR = np.array([1.2, 0.3, -0.6, -1.2, 0.8, 2.6, -0.4])  # a long move (> 1 s at 1.5 rad/s)
START_TOL = 1e-3  # [rad] first trajectory point vs the measured state (the arm is still at the start)
STEP_TOL = 1e-9  # [rad] above max_velocity / rate between points


def _driver(sim, protocol):  # type: ignore[no-untyped-def]
    link = RosbridgeLink(link_config(sim.port), read_only=True)
    link.connect(5.0)
    client = RosbridgeTrajectoryClient("127.0.0.1", sim.port, protocol=protocol)
    client.connect(5.0)
    return TrajectoryDriver(link, MODEL, FAST, client), link, client


@pytest.mark.slow
@pytest.mark.parametrize("protocol", ["ros2", "ros1"])
def test_drives_the_poses_with_trajectory_goals(sim, protocol):
    driver, link, client = _driver(sim, protocol)
    try:
        driver.wait_first_state()
        out = driver.run(list(enumerate(POSES)), auto=True)
    finally:
        client.close()
        link.close()
    assert out.status == "done" and len(out.reports) == 2
    for r, q in zip(out.reports, POSES, strict=True):
        assert r.error_rad <= FAST.settle_tol_rad
        np.testing.assert_allclose(r.state.positions_rad, q, atol=FAST.settle_tol_rad)
    goals = sim.fjt.goals
    assert [g.status for g in goals] == ["succeeded", "succeeded"] and all(
        g.ros1 == (protocol == "ros1") for g in goals
    )
    assert sim.received() == []  # nothing on the streamed command topic
    np.testing.assert_allclose(goals[0].positions_rad[0], Q_START, atol=START_TOL)  # starts from the measured state
    for g, q in zip(goals, POSES, strict=True):
        np.testing.assert_array_equal(g.positions_rad[-1], q)
        steps = np.abs(np.diff(g.positions_rad, axis=0)).max()
        assert steps <= FAST.max_velocity_rad_s / FAST.rate_hz + STEP_TOL
        np.testing.assert_allclose(np.diff(g.times_s), 1.0 / FAST.rate_hz, atol=1e-9)
    assert all(h.succeeded for h in driver.goals)


@pytest.mark.slow
def test_stale_state_cancels_the_goal(sim):
    driver, link, client = _driver(sim, "ros2")
    try:
        driver.wait_first_state()
        threading.Timer(0.3, lambda: setattr(sim, "publish_state", False)).start()
        with pytest.raises(RobotLinkError, match=r"pose 0: .*stale.*cancelled the trajectory goal"):
            driver.move_to(0, FAR)
        deadline = time.monotonic() + 2.0
        while sim.fjt.goals[-1].status == "active" and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sim.fjt.goals[-1].status == "cancelled"
        q_stop = sim.measured_q()
        time.sleep(0.3)
        assert np.abs(sim.measured_q() - q_stop).max() < 0.05  # the arm holds after the cancel
        assert np.abs(q_stop - FAR).max() > 0.1  # it stopped on the way
    finally:
        client.close()
        link.close()


def test_lost_connection_stops_the_driver(sim):
    driver, link, client = _driver(sim, "ros1")
    try:
        driver.wait_first_state()
        threading.Timer(0.3, sim.drop_connections).start()
        with pytest.raises(RobotLinkError, match="pose 0: lost"):
            driver.move_to(0, FAR)
        deadline = time.monotonic() + 2.0
        while client.is_connected and time.monotonic() < deadline:  # the client sees the close event too
            time.sleep(0.01)
        with pytest.raises(RobotLinkError, match="goal not sent"):
            client.send(MODEL.joint_names, [Q_START, FAR], [0.0, 1.0])
    finally:
        client.close()
        link.close()


def test_goal_checks_and_aborted_goal(sim):
    with pytest.raises(RobotLinkError, match="increasing times"):
        trajectory_goal(MODEL.joint_names, [Q_START, Q_START], [0.0, 0.0], "ros2")
    with pytest.raises(RobotLinkError, match=r"expected \(2, 7\) finite positions"):
        trajectory_goal(MODEL.joint_names, [Q_START, [np.nan] * 7], [0.0, 1.0], "ros2")
    goal = trajectory_goal(MODEL.joint_names, [Q_START], [1.5], "ros2")
    assert goal["trajectory"]["points"][0]["time_from_start"] == {"sec": 1, "nanosec": 500_000_000}
    client = RosbridgeTrajectoryClient("127.0.0.1", sim.port, protocol="ros2")
    client.connect(5.0)
    try:
        h = client.send(("a", "b"), [[0.0, 0.0]], [0.1])  # joint names the controller does not have
        assert h.done.wait(2.0)
        assert not h.succeeded and "status 6" in h.error
    finally:
        client.close()
