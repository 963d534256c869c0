"""A simulated FollowJointTrajectory controller for the loopback bridge (ROS 2 action ops and ROS 1 actionlib).

It accepts goals on ``action`` (ROS 2: ``send_action_goal`` / ``cancel_action_goal`` ops; ROS 1:
publishes on ``<action>/goal`` and ``<action>/cancel``), interpolates the trajectory's points
linearly in time as the follower's target, and answers with ``action_result`` (status 4,
SUCCEEDED) or a ``<action>/result`` message (status 3) when the last point's time has passed;
a cancelled goal ends with status 5 (ROS 2) / 2 (ROS 1, PREEMPTED) and the arm holds where its
target was. A goal whose joint names differ from the model's is aborted (status 6 / 4). A new
goal pre-empts the running one. Goals of a client whose connection closes are cancelled.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from exocal.geometry.se3 import Array
from exocal.robot.fjt_client import DEFAULT_ACTION


def _seconds(d: dict[str, Any]) -> float:
    return float(d.get("sec", d.get("secs", 0))) + 1e-9 * float(d.get("nanosec", d.get("nsecs", 0)))


@dataclass
class SimGoal:
    ws: Any
    goal_id: str
    ros1: bool
    times_s: Array  # (m,) [s] from start
    positions_rad: Array  # (m, n)
    start_s: float  # time.monotonic() at receipt
    status: str = "active"  # active | succeeded | cancelled | aborted


class SimTrajectoryServer:
    def __init__(self, joint_names: tuple[str, ...], action: str = DEFAULT_ACTION) -> None:
        self.joint_names = joint_names
        self.action = action.rstrip("/")
        self.goals: list[SimGoal] = []  # every goal received, in order
        self._active: SimGoal | None = None

    def handles(self, msg: dict[str, Any]) -> bool:
        op, topic = msg.get("op"), msg.get("topic")
        if op in ("send_action_goal", "cancel_action_goal"):
            return msg.get("action") == self.action
        return op == "publish" and topic in (f"{self.action}/goal", f"{self.action}/cancel")

    def on_message(self, ws: Any, msg: dict[str, Any], now_s: float) -> list[tuple[Any, str]]:
        """Handle one message; returns (connection, text) replies to send now."""
        op = msg.get("op")
        if op == "send_action_goal":
            return self._start(ws, str(msg.get("id", "")), msg.get("args") or {}, False, now_s)
        if op == "publish" and msg.get("topic") == f"{self.action}/goal":
            body = msg.get("msg") or {}
            gid = str((body.get("goal_id") or {}).get("id", ""))
            return self._start(ws, gid, body.get("goal") or {}, True, now_s)
        gid = str(msg.get("id", "")) if op == "cancel_action_goal" else str((msg.get("msg") or {}).get("id", ""))
        for g in self.goals:
            if g.goal_id == gid and g.status == "active":
                return self._end(g, "cancelled", now_s)
        return []

    def _start(self, ws: Any, gid: str, goal: dict[str, Any], ros1: bool, now_s: float) -> list[tuple[Any, str]]:
        traj = goal.get("trajectory") or {}
        pts = traj.get("points") or []
        names = tuple(traj.get("joint_names") or ())
        g = SimGoal(ws, gid, ros1, np.zeros(0), np.zeros((0, len(self.joint_names))), now_s)
        self.goals.append(g)
        out: list[tuple[Any, str]] = []
        if self._active is not None and self._active.status == "active":
            out += self._end(self._active, "cancelled", now_s)
        if names != self.joint_names or not pts:
            return out + self._end(g, "aborted", now_s)
        g.times_s = np.array([_seconds(p.get("time_from_start") or {}) for p in pts])
        g.positions_rad = np.array([p.get("positions") or [] for p in pts], dtype=np.float64)
        self._active = g
        return out

    def _end(self, g: SimGoal, status: str, now_s: float) -> list[tuple[Any, str]]:
        if g is self._active:
            self._active = None  # the follower keeps the last interpolated target: the arm holds there
        g.status = status
        if g.ros1:
            code = {"succeeded": 3, "cancelled": 2, "aborted": 4}[status]
            body = {
                "header": {"frame_id": ""},
                "status": {"goal_id": {"id": g.goal_id}, "status": code},
                "result": {"error_code": 0 if status == "succeeded" else -1, "error_string": status},
            }
            return [(g.ws, json.dumps({"op": "publish", "topic": f"{self.action}/result", "msg": body}))]
        code = {"succeeded": 4, "cancelled": 5, "aborted": 6}[status]
        values = {"error_code": 0 if status == "succeeded" else -1, "error_string": status}
        reply = {"op": "action_result", "id": g.goal_id, "action": self.action, "values": values, "status": code}
        reply["result"] = status == "succeeded"
        return [(g.ws, json.dumps(reply))]

    def target(self, now_s: float) -> Array | None:
        """(n,) [rad] where the running trajectory wants the arm now (None: no goal is running)."""
        g = self._active
        if g is None:
            return None
        t = now_s - g.start_s
        return np.array([np.interp(t, g.times_s, g.positions_rad[:, j]) for j in range(g.positions_rad.shape[1])])

    def step(self, now_s: float) -> list[tuple[Any, str]]:
        """Finish the running goal once its last point's time has passed."""
        g = self._active
        if g is not None and now_s - g.start_s >= g.times_s[-1]:
            return self._end(g, "succeeded", now_s)
        return []

    def drop(self, ws: Any, now_s: float) -> None:
        """A client's connection closed: its running goal stops where it is."""
        if self._active is not None and self._active.ws is ws:
            self._end(self._active, "cancelled", now_s)
