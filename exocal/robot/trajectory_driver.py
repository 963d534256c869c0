"""Drive an arm with FollowJointTrajectory goals (one per pose) instead of a streamed command topic.

The same safety rules as :class:`~exocal.robot.driver.PoseDriver` (whose interactive loop,
state checks and stillness test this class reuses):

* each goal starts from the MEASURED joints (its first point is the measured state at t = 0);
* the goal is the velocity-limited minimum-jerk segment of :mod:`exocal.motion.trajectory`,
  sampled at ``rate_hz`` (consecutive points differ by at most ``max_velocity / rate``);
* while the controller executes it, the link must stay connected and the measured state fresh;
  otherwise the goal is cancelled (when the connection still allows it) and RobotLinkError names
  the pose; a goal that runs longer than its duration + ``settle_timeout_s`` is cancelled too;
* after a successful result, the measured joints must come within ``settle_tol`` of the target
  and hold still (no commands are sent meanwhile); the settle error is reported.

The link (``RosbridgeLink(read_only=True)``) only supplies the measured state.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import RobotLinkError
from exocal.geometry import kinematics
from exocal.motion import trajectory
from exocal.robot.base import RobotLink
from exocal.robot.driver import DriveSettings, PoseDriver, SettleReport
from exocal.robot.fjt_client import GoalHandle, TrajectoryClient


class TrajectoryDriver(PoseDriver):
    """A PoseDriver whose moves are FollowJointTrajectory goals sent through ``client``."""

    def __init__(
        self,
        link: RobotLink,
        model: kinematics.RobotModel,
        settings: DriveSettings,
        client: TrajectoryClient,
        joint_names: tuple[str, ...] | None = None,
        notify: Callable[[str], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        super().__init__(link, model, settings, notify=notify, clock=clock, sleep=sleep)
        self.client = client
        self.joint_names = joint_names or model.joint_names
        self.goals: list[GoalHandle] = []

    def move_to(self, label: int, q_target: ArrayLike) -> SettleReport:
        target = kinematics.check_joint_limits(self.model, q_target, f"pose {label}")
        start = self._fresh(label, "starting the move").positions_rad
        seg = trajectory.plan_segment(start, target, self.s.max_velocity_rad_s, self.s.min_duration_s, self.s.rate_hz)
        positions, times = seg.positions_rad, seg.times_s  # (m, n), (m,): the measured state at t = 0
        self.notify(
            f"pose {label}: trajectory of {np.degrees(np.abs(target - start).max()):.1f} deg in {times[-1]:.1f} s"
        )
        try:
            goal = self.client.send(self.joint_names, positions, times)
        except RobotLinkError as exc:
            raise RobotLinkError(f"pose {label}: {exc}") from None
        self.goals.append(goal)
        self.n_commands += 1
        self.last_command = target
        t0 = self.clock()
        self._watch(label, goal, t0 + float(times[-1]) + self.s.settle_timeout_s)
        t_seg = self.clock() - t0
        return self._settle(label, target, t_seg, hold=False)  # no commands: the controller holds the goal

    def _watch(self, label: int, goal: GoalHandle, deadline_s: float) -> None:
        """Until the result: the state must stay fresh; stop (cancel) on any problem."""
        dt = 1.0 / self.s.rate_hz
        while not goal.done.is_set():
            try:
                self._fresh(label, "the controller executes the trajectory")
                if not self.client.is_connected:
                    raise RobotLinkError(f"pose {label}: lost the trajectory action connection")
            except RobotLinkError as exc:
                self.client.cancel(goal)
                raise RobotLinkError(f"{exc}; cancelled the trajectory goal") from None
            if self.clock() > deadline_s:
                self.client.cancel(goal)
                raise RobotLinkError(
                    f"pose {label}: no trajectory result within {self.s.settle_timeout_s:.1f} s after its end; "
                    "cancelled the goal (see `settle_timeout_s`)"
                )
            self.sleep(dt)
        if not goal.succeeded:
            raise RobotLinkError(f"pose {label}: the trajectory controller did not reach the pose ({goal.error})")
