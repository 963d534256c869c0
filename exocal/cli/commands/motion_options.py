"""The options `exocal drive-poses` and `exocal capture` share: motion, simulated robot, robot link, robot model.

Declared once, as the fields of :class:`MotionOptions` (an option group, see
:mod:`exocal.cli.option_groups`); each command takes one ``motion: MotionOptions`` parameter and
gets the driver's settings and the link's configuration from it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any

import typer

from exocal.cli.commands import robot_options as ro
from exocal.errors import ExocalError
from exocal.geometry import kinematics
from exocal.motion import trajectory

ROBOT, MOTION, SIM, CAMERA, OUTPUT = "Robot link", "Motion", "Simulated robot", "Camera", "Output"


def _panel(panel: str) -> Callable[[str, str], Any]:
    """typer.Option(flag, help=...) in the help panel ``panel``."""
    return lambda flag, help: typer.Option(flag, help=help, rich_help_panel=panel)


_motion, _sim, _robot = _panel(MOTION), _panel(SIM), _panel(ROBOT)


@dataclass(frozen=True)
class MotionOptions:
    """How the arm moves (the driver's settings), the simulated robot, the rosbridge link and the robot model."""

    auto: Annotated[bool, _motion("--auto", "Run all poses without asking (else Enter/b/q at each pose).")] = False
    duration: Annotated[float, _motion("--duration", "Minimum duration of each move [s].")] = (
        trajectory.DEFAULT_MIN_DURATION_S
    )
    max_velocity: Annotated[
        float,
        _motion(
            "--max-velocity", "Joint speed limit [rad/s] (a real arm: at most 2); moves last longer to respect it."
        ),
    ] = trajectory.DEFAULT_MAX_VELOCITY_RAD_S
    rate: Annotated[float, _motion("--rate", "Command rate [Hz] (50-250).")] = trajectory.DEFAULT_RATE_HZ
    state_timeout: Annotated[float, _robot("--state-timeout", "Wait this long for the first joint state [s].")] = 5.0
    settle_tol: Annotated[float, _motion("--settle-tol", "A pose is reached within this joint error [rad].")] = 0.01
    settle_timeout: Annotated[float, _motion("--settle-timeout", "Give up settling after this long [s].")] = 10.0
    sim: Annotated[bool, _sim("--sim", "Drive a simulated robot in-process (no hardware needed).")] = False
    sim_lag: Annotated[float, _sim("--sim-lag", "Time constant of the simulated follower [s].")] = 0.05
    time_scale: Annotated[
        float,
        _sim(
            "--time-scale",
            "[--sim] Run the simulated robot this many times faster than real time (a quick rehearsal).",
        ),
    ] = 1.0
    host: Annotated[str, _robot("--host", "rosbridge host.")] = "localhost"
    port: Annotated[int, _robot("--port", "rosbridge port.")] = 9090
    timeout: Annotated[float, _robot("--timeout", "rosbridge connect timeout [s].")] = 5.0
    state_topic: Annotated[str, _robot("--state-topic", "Measured sensor_msgs/JointState topic.")] = "/joint_states"
    command_topic: Annotated[str, _robot("--command-topic", "Command sensor_msgs/JointState topic.")] = (
        "/gello/joint_states"
    )
    namespace: Annotated[str, _robot("--namespace", "Prefix for both topics, e.g. /left.")] = ""
    joint_names: Annotated[
        str | None, _robot("--joint-names", "panda | fr3 | comma list (default: the robot model's).")
    ] = None
    robot: Annotated[str | None, _robot("--robot", "Robot model: panda | fr3 (default: the pose list's).")] = None
    urdf: ro.Urdf = None
    base_link: ro.BaseLink = None
    hand_link: ro.HandLink = None
    stale_s: Annotated[float, _robot("--stale-s", "Stop when no joint state arrived for this long [s].")] = 0.5

    def robot_model(self) -> Any:
        """The RobotModel ``--urdf`` or ``--robot`` names (default: the Panda)."""
        return ro.resolve_robot(self.robot, self.urdf, self.base_link, self.hand_link)

    def drive_settings(self) -> Any:
        """The driver's settings; with ``--sim --time-scale`` its timing is compressed to match."""
        from exocal.robot.driver import DriveSettings
        from exocal.robot.sim_follower import rehearsal_settings

        s = DriveSettings(
            max_velocity_rad_s=self.max_velocity,
            min_duration_s=self.duration,
            rate_hz=self.rate,
            state_timeout_s=self.state_timeout,
            settle_tol_rad=self.settle_tol,
            settle_timeout_s=self.settle_timeout,
            still_tol_rad=min(0.002, self.settle_tol / 2),
        )
        s.check()
        if not self.sim:
            trajectory.check_real_speed(self.max_velocity)
        if self.time_scale != 1.0:
            if not self.sim:
                raise ExocalError(f"--time-scale {self.time_scale:g} applies to the simulated robot only: add --sim")
            s = rehearsal_settings(s, self.time_scale)
        return s

    def link_config(self, model: kinematics.RobotModel) -> Any:
        """The rosbridge link's LinkConfig (default joint names: the model's own, panda_joint1.. or a description's)."""
        from exocal.robot.config import LinkConfig, resolve_joint_names

        try:
            names = (
                resolve_joint_names(self.joint_names, len(model.joint_names)) if self.joint_names else model.joint_names
            )
        except ValueError as exc:
            raise ExocalError(str(exc)) from None
        if not self.stale_s > 0:
            raise ExocalError(f"--stale-s: expected a positive number of seconds, got {self.stale_s}")
        from exocal.cli.options import check_host, check_number, check_port

        check_host("--host", self.host)
        check_port("--port", self.port)
        check_number("--timeout", self.timeout, unit="s")
        return LinkConfig(
            joint_names=names,
            host=self.host,
            port=self.port,
            timeout_s=self.timeout,
            state_topic=self.state_topic,
            command_topic=self.command_topic,
            namespace=self.namespace,
            stale_s=self.stale_s,
        )
