"""``control_msgs/FollowJointTrajectory`` goals over rosbridge (roslibpy, imported lazily).

Two protocols behind one small interface (:class:`TrajectoryClient`):

* ``ros2``: the ROS 2 action through rosbridge's ``send_action_goal`` / ``action_feedback`` /
  ``action_result`` / ``cancel_action_goal`` ops (roslibpy's ``ActionClient``);
* ``ros1``: the actionlib topics ``<server>/goal``, ``/result``, ``/feedback``, ``/cancel``.

Each client has its own rosbridge connection and, like :class:`~exocal.robot.rosbridge.RosbridgeLink`,
marks itself lost for good at the first close event (roslibpy would otherwise replay queued goals
after a reconnect) and refuses every later goal.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import RobotLinkError
from exocal.robot.connection import RosClient, RosConnection

Protocol_ = Literal["ros1", "ros2"]
ROS2_ACTION_TYPE = "control_msgs/action/FollowJointTrajectory"
ROS1_GOAL_TYPE = "control_msgs/FollowJointTrajectoryActionGoal"
ROS1_RESULT_TYPE = "control_msgs/FollowJointTrajectoryActionResult"
ROS1_FEEDBACK_TYPE = "control_msgs/FollowJointTrajectoryActionFeedback"
GOAL_ID_TYPE = "actionlib_msgs/GoalID"
DEFAULT_ACTION = "/joint_trajectory_controller/follow_joint_trajectory"
#: ROS 2 action_msgs/GoalStatus and ROS 1 actionlib_msgs/GoalStatus values that mean "succeeded".
ROS2_SUCCEEDED, ROS1_SUCCEEDED = 4, 3


def duration_msg(t_s: float, protocol: Protocol_) -> dict[str, int]:
    ns = round(t_s * 1e9)
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": sec, "nanosec": nsec} if protocol == "ros2" else {"secs": sec, "nsecs": nsec}


def trajectory_goal(
    joint_names: Sequence[str], positions_rad: ArrayLike, times_s: ArrayLike, protocol: Protocol_
) -> dict[str, Any]:
    """A FollowJointTrajectory goal: (m, n) positions [rad] reached at (m,) times from start [s].

    The trajectory header has no stamp: rosbridge fills it with "now" (start at once), as for commands.
    """
    q = np.asarray(positions_rad, dtype=np.float64)
    t = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if q.ndim != 2 or q.shape[0] != t.size or q.shape[1] != len(joint_names) or not np.all(np.isfinite(q)):
        raise RobotLinkError(f"refused trajectory: expected ({t.size}, {len(joint_names)}) finite positions [rad]")
    if t.size == 0 or np.any(np.diff(t) <= 0) or t[0] < 0:
        raise RobotLinkError("refused trajectory: expected increasing times from start >= 0 s")
    points = [
        {"positions": [float(v) for v in qi], "velocities": [], "accelerations": [], "effort": [],
         "time_from_start": duration_msg(float(ti), protocol)}
        for qi, ti in zip(q, t, strict=True)
    ]  # fmt: skip
    return {"trajectory": {"header": {"frame_id": ""}, "joint_names": list(joint_names), "points": points}}


@dataclass
class GoalHandle:
    """One goal: ``done`` is set when the result arrived (``succeeded``, ``status`` and ``error`` say how)."""

    goal_id: str
    done: threading.Event = field(default_factory=threading.Event)
    succeeded: bool = False
    status: int | None = None
    error: str = ""


class TrajectoryClient(Protocol):
    @property
    def is_connected(self) -> bool: ...

    def connect(self, timeout_s: float) -> None: ...

    def send(self, joint_names: Sequence[str], positions_rad: ArrayLike, times_s: ArrayLike) -> GoalHandle: ...

    def cancel(self, goal: GoalHandle) -> None: ...

    def close(self) -> None: ...


class RosbridgeTrajectoryClient(RosClient):
    """FollowJointTrajectory over rosbridge: ``protocol`` ``ros2`` (action ops) or ``ros1`` (actionlib topics)."""

    def __init__(
        self,
        host: str,
        port: int,
        action: str = DEFAULT_ACTION,
        protocol: Protocol_ = "ros2",
        transport: str | None = "asyncio",
    ) -> None:
        if protocol not in ("ros1", "ros2"):
            raise RobotLinkError(f"trajectory protocol '{protocol}': expected ros1 or ros2")
        self.host, self.port, self.action, self.protocol, self.transport = host, port, action, protocol, transport
        self._conn = RosConnection(host, port, transport)
        self._client: Any = None
        self._topics: dict[str, Any] = {}
        self._goals: dict[str, GoalHandle] = {}
        self._n = 0

    def connect(self, timeout_s: float) -> None:
        import roslibpy

        def failure(exc: str) -> str:
            return f"could not connect to rosbridge at {self.url} for {self.action} within {timeout_s:.1f} s ({exc})"

        self._conn.open(timeout_s, failure)
        if self.protocol == "ros2":
            self._client = roslibpy.ActionClient(
                self._conn.ros, self.action, ROS2_ACTION_TYPE, reconnect_on_close=False
            )
            return
        base = self.action.rstrip("/")
        for key, typ in (("goal", ROS1_GOAL_TYPE), ("cancel", GOAL_ID_TYPE)):
            self._topics[key] = self._conn.advertise(f"{base}/{key}", typ)
        self._topics["result"] = self._conn.subscribe(f"{base}/result", ROS1_RESULT_TYPE, self._on_ros1_result)

    def send(self, joint_names: Sequence[str], positions_rad: ArrayLike, times_s: ArrayLike) -> GoalHandle:
        import roslibpy

        goal = trajectory_goal(joint_names, positions_rad, times_s, self.protocol)
        if not self.is_connected:
            raise RobotLinkError(f"lost the connection to rosbridge at {self.url}: trajectory goal not sent")
        if self.protocol == "ros2":
            handle = GoalHandle("")

            def on_result(res: Any, h: GoalHandle = handle) -> None:
                self._finish(h, res, ok=True)

            def on_error(res: Any, h: GoalHandle = handle) -> None:
                self._finish(h, res, ok=False)

            gid = self._client.send_goal(roslibpy.Goal(goal), on_result, lambda _fb: None, on_error)
            handle.goal_id = str(gid)
            return handle
        self._n += 1
        wall = time.time()
        gid = f"exocal-{self.port}-{self._n}-{wall:.6f}"
        handle = GoalHandle(gid)
        self._goals[gid] = handle
        stamp = {"secs": int(wall), "nsecs": int((wall % 1) * 1e9)}
        body = {"header": {"frame_id": ""}, "goal_id": {"stamp": stamp, "id": gid}, "goal": goal}
        self._topics["goal"].publish(roslibpy.Message(body))
        return handle

    def _finish(self, h: GoalHandle, res: Any, ok: bool) -> None:
        data = dict(res) if res is not None else {}
        status = getattr(data.get("status"), "value", data.get("status"))
        h.status = int(status) if status is not None else None
        values = data.get("values") or {}
        code = int(values.get("error_code", 0) or 0) if isinstance(values, dict) else 0
        why = values.get("error_string", "") if isinstance(values, dict) else ""
        h.succeeded = ok and h.status == ROS2_SUCCEEDED and code == 0
        h.error = "" if h.succeeded else f"status {h.status}, error_code {code} {why}".strip()
        h.done.set()

    def _on_ros1_result(self, msg: dict[str, Any]) -> None:
        st = msg.get("status") or {}
        gid = str((st.get("goal_id") or {}).get("id", ""))
        h = self._goals.pop(gid, None)
        if h is None:
            return
        res = msg.get("result") or {}
        code = int(res.get("error_code", 0) or 0)
        h.status = int(st.get("status", -1))
        h.succeeded = h.status == ROS1_SUCCEEDED and code == 0
        h.error = "" if h.succeeded else f"status {h.status}, error_code {code} {res.get('error_string', '')}".strip()
        h.done.set()

    def cancel(self, goal: GoalHandle) -> None:
        """Ask the controller to stop the goal (best effort: nothing to do when the connection is gone)."""
        import roslibpy

        if not self.is_connected or goal.done.is_set():
            return
        with contextlib.suppress(Exception):
            if self.protocol == "ros2":
                self._client.cancel_goal(goal.goal_id)
            else:
                self._topics["cancel"].publish(roslibpy.Message({"stamp": {"secs": 0, "nsecs": 0}, "id": goal.goal_id}))
