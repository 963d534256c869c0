"""The pose driver over the in-memory FakeRobotLink: start from measured, limits, keys, failures."""

import numpy as np
import pytest
from command_stream import max_window_speed

from exocal.errors import ExocalError, RobotLinkError
from exocal.geometry import kinematics
from exocal.robot.base import FakeRobotLink, JointState
from exocal.robot.driver import DriveSettings, PoseDriver, StillWindow, check_poses

MODEL = kinematics.panda()
Q_START = np.array([0.21, -0.43, 0.17, -2.05, 0.12, 1.93, 0.61])  # non-trivial measured start [rad]
POSES = [
    np.array([0.35, -0.35, 0.10, -2.00, 0.05, 1.85, 0.70]),
    np.array([0.10, -0.55, 0.25, -2.20, 0.20, 2.00, 0.50]),
    np.array([0.30, -0.40, 0.05, -2.10, 0.10, 1.90, 0.80]),
]
FAST = DriveSettings(
    max_velocity_rad_s=2.0,
    min_duration_s=0.05,
    rate_hz=100.0,
    settle_tol_rad=0.01,
    settle_timeout_s=2.0,
    still_window_s=0.05,
)
STEP_TOL = 1e-9  # float slack on the per-sample step limit [rad]


def make(link=None, settings=FAST):
    link = link or FakeRobotLink(Q_START, tau_s=0.005)
    link.connect(1.0)
    return link, PoseDriver(link, MODEL, settings)


def command_array(link):
    return np.stack([q for _, q in link.commands])


@pytest.mark.slow
def test_auto_starts_at_measured_and_respects_velocity_limit():
    link, drv = make()
    out = drv.run(list(enumerate(POSES)), auto=True)
    assert out.status == "done"
    assert [r.index for r in out.reports] == [0, 1, 2]
    cmds = command_array(link)
    assert np.max(np.abs(cmds[0] - Q_START)) <= 1e-12
    step = np.abs(np.diff(cmds, axis=0)).max()
    assert step <= FAST.max_velocity_rad_s / FAST.rate_hz + STEP_TOL
    for r, q in zip(out.reports, POSES, strict=True):
        assert r.error_rad <= FAST.settle_tol_rad
        assert np.array_equal(r.target_rad, q)
    assert np.array_equal(cmds[-1], POSES[-1])


@pytest.mark.slow
def test_back_and_quit_keys():
    link, drv = make()
    keys = iter(["", "", "b", "x", "q"])
    prompts = []

    def prompt(text):
        prompts.append(text)
        return next(keys)

    out = drv.run(list(enumerate(POSES)), auto=False, prompt=prompt)
    assert out.status == "quit"
    assert [r.index for r in out.reports] == [0, 1, 0]
    assert "go to pose 0" in prompts[0]
    n = len(link.commands)
    assert np.array_equal(link.commands[-1][1], POSES[0])
    assert n == out.n_commands  # nothing was sent after quitting


def test_back_at_first_pose_and_the_end_of_input_is_an_error_not_a_quit():
    """Keys that run out (stdin not a terminal, a script without q) end the run with an error naming `auto`."""
    _, drv = make()
    keys = iter(["", "b"])
    told: list[str] = []
    drv.notify = told.append

    def prompt(_text):
        try:
            return next(keys)
        except StopIteration:
            raise EOFError from None

    with pytest.raises(ExocalError, match=r"the input ended at a prompt .* or pass `auto`"):
        drv.run(list(enumerate(POSES)), auto=False, prompt=prompt)
    assert "no earlier pose to go back to" in told  # the b at the first pose was answered, then the input ended
    out = drv.run(list(enumerate(POSES)), auto=False, prompt=lambda _t: "q")
    assert out.status == "quit" and out.reports == []


def test_enter_after_last_pose_finishes():
    _, drv = make()
    out = drv.run([(7, POSES[0])], auto=False, prompt=lambda _t: "")
    assert out.status == "done"
    assert [r.index for r in out.reports] == [7]


def test_lost_connection_stops_at_once_and_names_the_pose():
    link = FakeRobotLink(Q_START, tau_s=0.005, fail_after_commands=12)
    link, drv = make(link)
    with pytest.raises(RobotLinkError, match="pose 0: lost"):
        drv.run(list(enumerate(POSES)), auto=True)
    assert len(link.commands) == 12


def test_stale_state_stops_and_names_the_pose():
    slow = DriveSettings(max_velocity_rad_s=0.3, min_duration_s=1.0, rate_hz=100.0, settle_timeout_s=1.0)
    link = FakeRobotLink(Q_START, tau_s=0.005, stale_s=0.1, freeze_state_after_commands=5)
    link, drv = make(link, slow)
    with pytest.raises(RobotLinkError, match=r"pose 0: .*stale"):
        drv.run(list(enumerate(POSES)), auto=True)
    # stopped within ~stale_s of the freeze: 0.1 s x 100 Hz, plus up to 0.15 s of scheduler jitter on a
    # loaded 2-core machine (seen once in a full-suite run); without the check the 1 s segment sends ~100 more
    assert len(link.commands) <= 5 + 10 + 15


def test_settle_timeout_is_an_error_naming_the_joint():
    settings = DriveSettings(max_velocity_rad_s=2.0, min_duration_s=0.05, settle_timeout_s=0.2)
    link = FakeRobotLink(Q_START, tau_s=50.0)  # a follower that barely moves
    link, drv = make(link, settings)
    with pytest.raises(RobotLinkError, match=r"pose 0: the arm did not settle .*panda_joint"):
        drv.run(list(enumerate(POSES)), auto=True)


def test_later_segments_start_from_measured_when_the_arm_was_moved():
    link, drv = make()
    drv.move_to(0, POSES[0])
    pushed = POSES[0] + np.array([0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0])  # someone pushed joint 4 by 0.1 rad
    link.push_to(pushed)
    n = len(link.commands)
    drv.move_to(1, POSES[1])
    assert np.max(np.abs(link.commands[n][1] - pushed)) < 1e-9


def test_check_poses_names_pose_and_joint():
    bad = [POSES[0].tolist(), [0.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0]]  # joint 4 must be negative
    with pytest.raises(ExocalError, match=r"poses.json: pose 1: panda_joint4 = 0.5000 rad is outside"):
        check_poses(MODEL, bad, "poses.json")
    with pytest.raises(ExocalError, match=r"pose 0: expected 7 joints .* got 6"):
        check_poses(MODEL, [[0.0] * 6], "poses.json")
    with pytest.raises(ExocalError, match="empty"):
        check_poses(MODEL, [], "poses.json")


def test_interactive_without_prompt_is_refused():
    _, drv = make()
    with pytest.raises(ExocalError, match="`auto`"):
        drv.run(list(enumerate(POSES)), auto=False)


class StallingClock:
    """A fake monotonic clock whose sleep overshoots by ``stall_s`` every ``every``-th call (a starved sender)."""

    def __init__(self, every: int, stall_s: float) -> None:
        self.t, self.calls, self.every, self.stall_s = 100.0, 0, every, stall_s

    def __call__(self) -> float:
        return self.t

    def sleep(self, d: float) -> None:
        self.calls += 1
        self.t += d + (self.stall_s if self.calls % self.every == 0 else 0.0)


VMAX = 0.4  # [rad/s], the limit of the measurement
WINDOW_S = 0.1


def test_a_stalled_sender_shifts_its_schedule_instead_of_catching_up():
    clock = StallingClock(every=7, stall_s=0.15)
    settings = DriveSettings(max_velocity_rad_s=VMAX, min_duration_s=0.05, rate_hz=100.0, settle_timeout_s=30.0)
    link = FakeRobotLink(Q_START, tau_s=0.005, clock=clock)
    link.connect(1.0)
    drv = PoseDriver(link, MODEL, settings, clock=clock, sleep=clock.sleep)
    target = Q_START + np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    report = drv.move_to(0, target)
    times = [t for t, _ in link.commands]
    cmds = command_array(link)
    planned_s = 1.875 * 0.5 / VMAX
    assert max_window_speed(times, cmds, WINDOW_S) <= VMAX * (1 + 1e-9)
    assert np.min(np.diff(times)) >= 1.0 / settings.rate_hz - 1e-9
    assert report.segment_s > planned_s + 10 * 0.15  # the stalls really delayed the sender (schedule shifted)
    assert np.array_equal(cmds[-1], target)
    assert report.error_rad <= settings.settle_tol_rad


def test_still_window_keeps_newer_states_of_its_span_only():
    w = StillWindow(keep_s=0.1)
    for t, q0 in ((0.0, 0.0), (0.05, 0.02), (0.05, 9.0), (0.12, 0.01), (0.16, 0.015)):
        w.add(JointState(np.array([q0, 0.0]), t))  # the repeated stamp 0.05 is not newer: ignored
    assert [st.stamp_s for st in w.states] == [0.12, 0.16]  # 0.0 and 0.05 are older than 0.16 - 0.1
    assert w.span_s == pytest.approx(0.04) and w.motion_rad == pytest.approx(0.005)
