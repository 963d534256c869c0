"""The simulated Franka/GELLO follower behind the loopback bridge (:mod:`exocal.robot.sim_bridge`).

It copies ``position[0:n]`` of each ``sensor_msgs/JointState`` command in order (names ignored),
drops commands whose header stamp is older than 0.5 s (a missing stamp counts as fresh: rosbridge
fills it with "now"), and its joints follow the last applied command with a first-order lag,
``time_scale`` times faster than real time. Its measured joints go out as a ``JointState`` with the
model's joint names. :func:`rehearsal_settings` compresses the driver's timing to a time scale.
Not thread-safe: the bridge calls it under its own lock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from exocal.errors import RobotLinkError
from exocal.geometry.se3 import Array
from exocal.robot.base import lag_toward
from exocal.robot.driver import DriveSettings

#: The "ready" pose of a Panda (n,) [rad]: a safe, non-singular start.
READY_Q_RAD = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
#: The follower drops commands older than this [s].
FOLLOWER_MAX_AGE_S = 0.5


@dataclass(frozen=True)
class ReceivedCommand:
    """One command as the simulated follower saw it: receive time [s, time.monotonic] and (n,) [rad]."""

    recv_s: float
    positions_rad: Array
    dropped: str | None = None  # why the follower ignored it, or None when applied


def check_time_scale(time_scale: float) -> float:
    """``time_scale`` as a float; RobotLinkError unless it is a positive, finite factor."""
    if not (math.isfinite(time_scale) and time_scale > 0):
        raise RobotLinkError(f"`time_scale`: expected a positive factor, got {time_scale}")
    return float(time_scale)


def received_command(body: dict[str, Any], n: int, recv_s: float, wall_s: float) -> ReceivedCommand:
    """What the follower makes of a JointState command ``body`` received at ``recv_s`` [s, monotonic]
    when the wall clock reads ``wall_s`` [s]: its first ``n`` positions [rad], or why it drops them."""
    positions = np.asarray(body.get("position") or [], dtype=np.float64).reshape(-1)
    dropped = None
    stamp = (body.get("header") or {}).get("stamp")
    if stamp is not None:  # a client-set stamp is kept by rosbridge; the follower checks its age
        secs = float(stamp.get("secs", stamp.get("sec", 0))) + 1e-9 * float(stamp.get("nsecs", stamp.get("nanosec", 0)))
        if wall_s - secs > FOLLOWER_MAX_AGE_S:
            dropped = f"header stamp {secs:.3f} is older than {FOLLOWER_MAX_AGE_S} s"
    if positions.size < n:
        dropped = f"{positions.size} positions, the follower copies position[0:{n}]"
    return ReceivedCommand(recv_s, positions[:n].copy(), dropped)


def joint_state_message(joint_names: Sequence[str], q_rad: Array, wall_s: float) -> dict[str, Any]:
    """The measured joints (n,) [rad] as a ``sensor_msgs/JointState`` body stamped with the wall clock [s]."""
    return {
        "header": {"stamp": {"secs": int(wall_s), "nsecs": int((wall_s % 1) * 1e9)}, "frame_id": ""},
        "name": list(joint_names),
        "position": q_rad.tolist(),
        "velocity": [],
        "effort": [],
    }


class SimFollower:
    """The follower's joints: (n,) [rad] ``q_rad`` moving toward ``target_rad``, advanced to a monotonic time."""

    def __init__(self, q0_rad: Array, tau_s: float, time_scale: float, t0_s: float) -> None:
        self.time_scale = check_time_scale(time_scale)
        self.tau_s = float(tau_s)
        self.q_rad = q0_rad.copy()
        self.target_rad = q0_rad.copy()
        self.t_last_s = t0_s
        self.commands: list[ReceivedCommand] = []

    def advance(self, now_s: float) -> None:
        """Move the joints on to ``now_s`` [s, monotonic] (``time_scale`` times the elapsed time)."""
        dt = max(0.0, now_s - self.t_last_s) * self.time_scale
        self.q_rad = lag_toward(self.q_rad, self.target_rad, dt, self.tau_s)
        self.t_last_s = now_s

    def apply(self, command: ReceivedCommand) -> None:
        """Record ``command``; unless it was dropped, it is the new target from its receive time on."""
        self.advance(command.recv_s)
        self.commands.append(command)
        if command.dropped is None:
            self.target_rad = command.positions_rad


def rehearsal_settings(settings: DriveSettings, time_scale: float) -> DriveSettings:
    """The driver's timing for a simulated robot running ``time_scale`` times faster than real time.

    Moves, settle timeouts and the stillness window shrink by the factor and the speed limit grows by
    it, so the same trajectories play back faster; the command rate (>= 50 Hz) is kept.
    """
    k = check_time_scale(time_scale)
    return replace(
        settings,
        max_velocity_rad_s=settings.max_velocity_rad_s * k,
        min_duration_s=settings.min_duration_s / k,
        settle_timeout_s=settings.settle_timeout_s / k if k < 1 else settings.settle_timeout_s,
        still_window_s=max(settings.still_window_s / k, 0.03),  # >= a few state messages
    )
