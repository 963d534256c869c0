"""Drive an arm through a list of joint poses over any RobotLink, safely.

* The first segment starts from the MEASURED joints; later ones from the last command
  (or from the measured joints when the arm is no longer there, so no command ever
  pulls the arm towards a stale target).
* Each segment is a velocity-limited minimum-jerk profile (exocal.trajectory) published
  at a fixed rate; consecutive commands differ by at most ``max_velocity / rate``.
* Consecutive samples of a segment are sent at least ``1 / rate`` apart: when the sender
  falls behind (a starved process) the rest of the schedule is shifted, missed samples are
  never sent back to back, so the commanded speed over any window stays within the limit.
* Before every command the link must be connected and its state fresh; otherwise
  publishing stops at once and RobotLinkError names the pose.
* After a segment the driver holds the target until the measured joints are within
  ``settle_tol`` and still, and reports the settle error.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import ExocalError, RobotLinkError
from exocal.geometry import kinematics
from exocal.geometry.se3 import Array
from exocal.motion import trajectory
from exocal.robot.base import JointState, RobotLink, fresh_state

Prompt = Callable[[str], str]
#: The input ended at a prompt: the keys are read from stdin, which is not a terminal or ran out of keys.
INPUT_ENDED = (
    "the input ended at a prompt (stdin is not a terminal, or its keys ran out before q): run it in a terminal "
    "for the Enter / b / q keys, or pass `auto` to run every pose without asking"
)


@dataclass(frozen=True)
class DriveSettings:
    max_velocity_rad_s: float = trajectory.DEFAULT_MAX_VELOCITY_RAD_S
    min_duration_s: float = trajectory.DEFAULT_MIN_DURATION_S
    rate_hz: float = trajectory.DEFAULT_RATE_HZ
    state_timeout_s: float = 5.0
    settle_tol_rad: float = 0.01
    settle_timeout_s: float = 10.0
    still_tol_rad: float = 0.002  # max joint motion [rad] over still_window_s to count as still
    still_window_s: float = 0.2

    def check(self) -> None:
        trajectory.check_settings(self.max_velocity_rad_s, self.min_duration_s, self.rate_hz)
        for name, v in (
            ("`state_timeout_s`", self.state_timeout_s),
            ("`settle_tol_rad`", self.settle_tol_rad),
            ("`settle_timeout_s`", self.settle_timeout_s),
        ):
            if not v > 0:
                raise ExocalError(f"{name}: expected a positive number, got {v}")


@dataclass(frozen=True)
class SettleReport:
    """How well pose ``index`` was reached: max |measured - target| [rad] and at which joint."""

    index: int
    target_rad: Array  # (n,) [rad]
    state: JointState  # measured when settled
    error_rad: float
    worst_joint: str
    segment_s: float
    settle_s: float


@dataclass
class DriveOutcome:
    status: Literal["done", "quit"]
    reports: list[SettleReport] = field(default_factory=list)
    n_commands: int = 0


def check_poses(model: kinematics.RobotModel, poses: Sequence[Sequence[float]], where: str) -> Array:
    """(m, n) [rad]: every pose has the model's joint count and lies inside its limits (names pose and joint)."""
    if len(poses) == 0:
        raise ExocalError(f"{where}: the pose list is empty; expected at least one pose")
    return np.stack([kinematics.check_joint_limits(model, q, f"{where}: pose {i}") for i, q in enumerate(poses)])


class StillWindow:
    """The measured states of the last ``keep_s`` [s] (by stamp): their time span and joint motion."""

    def __init__(self, keep_s: float) -> None:
        self.keep_s = keep_s
        self.states: list[JointState] = []

    def add(self, st: JointState) -> None:
        """Add ``st`` if newer than the last one, and drop the states older than ``keep_s`` before it."""
        if not self.states or st.stamp_s > self.states[-1].stamp_s:
            self.states.append(st)
        self.states = [h for h in self.states if h.stamp_s >= st.stamp_s - self.keep_s]

    @property
    def span_s(self) -> float:
        return self.states[-1].stamp_s - self.states[0].stamp_s

    @property
    def motion_rad(self) -> float:
        """The largest joint's peak-to-peak range over the window [rad]."""
        return float(np.ptp(np.stack([h.positions_rad for h in self.states]), axis=0).max())


class PoseDriver:
    """Moves ``link`` to targets; ``notify`` gets one-line progress messages (no printing here)."""

    def __init__(
        self,
        link: RobotLink,
        model: kinematics.RobotModel,
        settings: DriveSettings,
        notify: Callable[[str], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        settings.check()
        self.link, self.model, self.s = link, model, settings
        self.notify = notify or (lambda _m: None)
        self.clock, self.sleep = clock, sleep
        self.last_command: Array | None = None
        self.n_commands = 0

    def wait_first_state(self) -> JointState:
        st = self.link.wait_for_state(self.s.state_timeout_s)
        kinematics.check_joint_count(self.model, st.positions_rad, "measured joint state")
        return st

    def _send(self, q: Array, label: int) -> None:
        try:
            self.link.send_positions(q)
        except RobotLinkError as exc:
            raise RobotLinkError(f"pose {label}: {exc}") from None
        self.last_command = q
        self.n_commands += 1

    def _fresh(self, label: int, doing: str) -> JointState:
        try:
            return fresh_state(self.link, f"while {doing}", now_s=self.clock())
        except RobotLinkError as exc:
            raise RobotLinkError(f"pose {label}: {exc}") from None

    def move_to(self, label: int, q_target: ArrayLike) -> SettleReport:
        """Drive to ``q_target`` (n,) [rad] and wait until settled; ``label`` names the pose in messages."""
        target = kinematics.check_joint_limits(self.model, q_target, f"pose {label}")
        measured = self._fresh(label, "starting the move").positions_rad
        start = measured
        if self.last_command is not None and np.max(np.abs(measured - self.last_command)) <= self.s.settle_tol_rad:
            start = self.last_command
        seg = trajectory.plan_segment(start, target, self.s.max_velocity_rad_s, self.s.min_duration_s, self.s.rate_hz)
        self.notify(
            f"pose {label}: moving {np.degrees(np.abs(target - start).max()):.1f} deg in {seg.duration_s:.1f} s"
        )
        dt = 1.0 / self.s.rate_hz
        t0 = self.clock()
        due = t0
        for q in seg.positions_rad:
            self._wait_until(due)
            self._fresh(label, "driving to it")
            self._send(q, label)
            sent_at = self.clock()  # after the send: a link that returns once its frame left (rosbridge) counts
            # Late (a starved process): shift the rest of the schedule, never catch up. Consecutive
            # commands are therefore at least dt apart (as they leave, for such a link), so no window sees
            # more than its share of steps.
            due = max(due, sent_at) + dt
        t_seg = self.clock() - t0
        return self._settle(label, target, t_seg)

    def _wait_until(self, t: float) -> None:
        delay = t - self.clock()
        if delay > 0:
            self.sleep(delay)

    def _settle(self, label: int, target: Array, t_seg: float, hold: bool = True) -> SettleReport:
        """Until the measured joints are within ``settle_tol`` of ``target`` and still.

        ``hold``: keep commanding ``target`` on the streaming schedule (the follower drops a stale
        stream); otherwise only watch (a trajectory controller holds the goal's end itself).
        """
        dt = 1.0 / self.s.rate_hz
        t0 = self.clock()
        window = StillWindow(self.s.still_window_s + dt)
        due = t0 + dt  # the segment's last command went out at about t0
        while True:
            if hold:
                self._wait_until(due)
            st = self._fresh(label, "settling")
            if hold:
                due = max(due, self.clock()) + dt  # the same schedule shift as while moving
                self._send(target, label)  # keep the follower's command stream fresh while holding
            window.add(st)
            err = np.abs(st.positions_rad - target)
            j = int(np.argmax(err))
            if err.max() <= self.s.settle_tol_rad and self._still(window):
                return SettleReport(
                    label, target, st, float(err[j]), self.model.joint_names[j], t_seg, self.clock() - t0
                )
            if self.clock() - t0 > self.s.settle_timeout_s:
                raise RobotLinkError(
                    f"pose {label}: the arm did not settle within {self.s.settle_timeout_s:.1f} s"
                    f"{'' if hold else ' after its goal'}: "
                    f"{self.model.joint_names[j]} is {np.degrees(err[j]):.2f} deg from the target "
                    f"(`settle_tol_rad` {np.degrees(self.s.settle_tol_rad):.2f} deg)"
                    f"{'; stopped publishing' if hold else ''}"
                )
            if not hold:
                self.sleep(dt)

    def _still(self, window: StillWindow) -> bool:
        return window.span_s >= self.s.still_window_s and window.motion_rad <= self.s.still_tol_rad

    def wait_still(self, label: int) -> JointState:
        """Watch (no commands) until the measured joints are still over ``still_window_s`` (manual mode)."""
        dt = 1.0 / self.s.rate_hz
        t0 = self.clock()
        window = StillWindow(self.s.still_window_s + dt)
        while True:
            st = self._fresh(label, "waiting for the arm to stop")
            window.add(st)
            if self._still(window):
                return st
            if self.clock() - t0 > self.s.settle_timeout_s:
                raise RobotLinkError(
                    f"pose {label}: the arm did not hold still within {self.s.settle_timeout_s:.1f} s "
                    f"(moved {np.degrees(window.motion_rad):.2f} deg in {self.s.still_window_s:.1f} s)"
                )
            self.sleep(dt)

    def run(
        self,
        poses: Sequence[tuple[int, ArrayLike]],
        auto: bool,
        prompt: Prompt | None = None,
        on_settled: Callable[[SettleReport], None] | None = None,
    ) -> DriveOutcome:
        """Visit ``poses`` ((label, q (n,) [rad]) pairs) in order; interactive keys: Enter / b / q."""
        out = DriveOutcome("done")
        if not poses:
            return out
        if not auto and prompt is None:
            raise ExocalError("interactive driving needs a prompt (or use `auto`)")
        cur = -1
        while True:
            if auto:
                if cur + 1 >= len(poses):
                    break
                key = ""
            else:
                assert prompt is not None
                try:
                    key = prompt(self._prompt_text(cur, poses)).strip().lower()
                except EOFError:  # stdin ended (not a terminal, or a script's keys ran out): not a quit asked for
                    raise ExocalError(INPUT_ENDED) from None
            if key in ("", "n"):
                if cur + 1 >= len(poses):
                    break
                nxt = cur + 1
            elif key == "b":
                if cur <= 0:
                    self.notify("no earlier pose to go back to")
                    continue
                nxt = cur - 1
            elif key == "q":
                out.status = "quit"
                self.notify(
                    f"quit: stopped publishing; the arm stays where it is"
                    f"{f' (at pose {poses[cur][0]})' if cur >= 0 else ''}"
                )
                break
            else:
                self.notify(f"unknown key '{key}': Enter = next pose, b = back, q = quit")
                continue
            label, q = poses[nxt]
            report = self.move_to(label, q)
            cur = nxt
            out.reports.append(report)
            if on_settled is not None:
                on_settled(report)
        out.n_commands = self.n_commands
        return out

    @staticmethod
    def _prompt_text(cur: int, poses: Sequence[tuple[int, ArrayLike]]) -> str:
        if cur + 1 >= len(poses):
            return f"[last pose {poses[cur][0]} reached] Enter = finish, b = back, q = quit"
        where = "start" if cur < 0 else f"pose {poses[cur][0]}"
        return f"[{where}] Enter = go to pose {poses[cur + 1][0]} ({cur + 2}/{len(poses)}), b = back, q = quit"
