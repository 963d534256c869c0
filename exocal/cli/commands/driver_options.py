"""Which driver moves the arm: ``--driver gello`` (a streamed JointState topic) or ``follow-joint-trajectory``.

``gello`` publishes ``sensor_msgs/JointState`` commands to ``--command-topic`` at ``--rate`` (the
GELLO-style follower). ``follow-joint-trajectory`` sends one ``control_msgs/FollowJointTrajectory``
goal per pose to ``--action`` (ROS 2 action over rosbridge, or the ROS 1 actionlib topics with
``--action-protocol ros1``) and only reads the joint states. Both start from the measured joints,
respect ``--max-velocity``, check the settle error and stop on a lost connection or a stale state.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Annotated, Any

import typer

from exocal.errors import ExocalError
from exocal.geometry import kinematics
from exocal.robot.fjt_client import DEFAULT_ACTION

GELLO, FJT = "gello", "follow-joint-trajectory"
DRIVERS = (GELLO, FJT)
__all__ = ["DEFAULT_ACTION", "DRIVERS", "FJT", "GELLO", "DriverOptions", "check_driver", "make_driver"]


@dataclass(frozen=True)
class DriverOptions:
    """Which driver moves the arm and the trajectory driver's action (an option group: exocal.cli.option_groups)."""

    driver: Annotated[
        str,
        typer.Option(
            "--driver",
            help="gello (stream JointState commands to --command-topic) | follow-joint-trajectory "
            "(one FollowJointTrajectory goal per pose to --action).",
        ),
    ] = GELLO
    action: Annotated[
        str,
        typer.Option("--action", help="[follow-joint-trajectory] The controller's action (ROS 2) or actionlib name."),
    ] = DEFAULT_ACTION
    action_protocol: Annotated[
        str,
        typer.Option(
            "--action-protocol", help="[follow-joint-trajectory] ros2 (rosbridge action ops) | ros1 (actionlib)."
        ),
    ] = "ros2"

    def trajectory(self) -> bool:
        """True for the trajectory driver (it only reads the joint states); refuses unknown names."""
        return check_driver(self.driver, self.action_protocol)


def check_driver(driver: str, protocol: str) -> bool:
    """True for the trajectory driver; refuses unknown names with the valid choices."""
    if driver not in DRIVERS:
        raise ExocalError(f"--driver '{driver}': expected one of {', '.join(DRIVERS)}")
    if protocol not in ("ros1", "ros2"):
        raise ExocalError(f"--action-protocol '{protocol}': expected ros2 or ros1")
    return driver == FJT


@contextlib.contextmanager
def make_driver(
    options: DriverOptions, link: Any, model: kinematics.RobotModel, settings: Any, notify: Callable[[str], None]
) -> Iterator[Any]:
    """A PoseDriver (gello) or a TrajectoryDriver with its own connected action client on the link's bridge."""
    from exocal.robot.driver import PoseDriver

    action, protocol = options.action, options.action_protocol
    if not options.trajectory():
        yield PoseDriver(link, model, settings, notify=notify)
        return
    from exocal.robot.fjt_client import RosbridgeTrajectoryClient
    from exocal.robot.trajectory_driver import TrajectoryDriver

    cfg = link.config
    client = RosbridgeTrajectoryClient(cfg.host, cfg.port, action, "ros1" if protocol == "ros1" else "ros2")
    try:
        client.connect(cfg.timeout_s)
        notify(f"driving with FollowJointTrajectory goals to {action} ({protocol})")
        yield TrajectoryDriver(link, model, settings, client, joint_names=tuple(cfg.joint_names), notify=notify)
    finally:
        client.close()
