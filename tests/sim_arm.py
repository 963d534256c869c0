"""The simulated Panda the robot tests drive over rosbridge: start joints, two poses, fast settings, a link to it."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from exocal.geometry import kinematics
from exocal.robot.config import LinkConfig
from exocal.robot.driver import DriveSettings
from exocal.robot.rosbridge import RosbridgeLink

MODEL = kinematics.panda()
Q_START = np.array([0.21, -0.43, 0.17, -2.05, 0.12, 1.93, 0.61])  # non-trivial initial measured joints [rad]
POSES = [
    np.array([0.45, -0.30, 0.05, -1.90, 0.00, 1.80, 0.75]),
    np.array([0.05, -0.60, 0.30, -2.25, 0.25, 2.05, 0.45]),
]
FAST = DriveSettings(
    max_velocity_rad_s=1.5,
    min_duration_s=0.1,
    rate_hz=100.0,
    settle_tol_rad=0.005,
    settle_timeout_s=3.0,
    still_window_s=0.1,
)


def link_config(port: int, **kw: Any) -> LinkConfig:
    """The Panda's joints over the loopback rosbridge at ``port``."""
    return LinkConfig(joint_names=MODEL.joint_names, host="127.0.0.1", port=port, **kw)


def connect(sim: Any, **kw: Any) -> RosbridgeLink:
    """A RosbridgeLink connected to the loopback bridge ``sim`` (a SimBridge)."""
    link = RosbridgeLink(link_config(sim.port, **kw))
    link.connect(5.0)
    return link


def wait_received(sim: Any, n: int, timeout_s: float = 2.0) -> list[Any]:
    """The commands the sim received, once ``n`` arrived (in-flight ones land after close returns)."""
    t0 = time.monotonic()
    while len(sim.received()) < n and time.monotonic() - t0 < timeout_s:
        time.sleep(0.01)
    return sim.received()
