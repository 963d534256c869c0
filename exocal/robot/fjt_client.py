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


class RosbridgeTrajectoryClient:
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
        self._ros: Any = None
        self._client: Any = None
        self._topics: dict[str, Any] = {}
        self._goals: dict[str, GoalHandle] = {}
        self._lost = False
        self._n = 0

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    @property
    def is_connected(self) -> bool:
        from exocal.robot.rosbridge import _socket_open

        if self._ros is None or self._lost or not self._ros.is_connected:
            return False
        if not _socket_open(self._ros):  # closing handshake started: lost, before roslibpy's close event
            self._on_close()
            return False
        return True

    def connect(self, timeout_s: float) -> None:
        import roslibpy

        from exocal.robot.rosbridge import make_ros, stop_reconnecting

        try:
            self._ros = make_ros(self.host, self.port, self.transport)
            self._ros.run(timeout=timeout_s)
        except (roslibpy.core.RosTimeoutError, OSError) as exc:
            if self._ros is not None:
                stop_reconnecting(self._ros)
            self._ros = None
            raise RobotLinkError(
                f"could not connect to rosbridge at {self.url} for {self.action} within {timeout_s:.1f} s ({exc})"
            ) from None
        self._ros.on("close", self._on_close)
        if self.protocol == "ros2":
            self._client = roslibpy.ActionClient(self._ros, self.action, ROS2_ACTION_TYPE, reconnect_on_close=False)
            return
        base = self.action.rstrip("/")
        for key, typ in (("goal", ROS1_GOAL_TYPE), ("cancel", GOAL_ID_TYPE)):
            t = roslibpy.Topic(self._ros, f"{base}/{key}", typ, reconnect_on_close=False)
            t.advertise()
            self._topics[key] = t
        result = roslibpy.Topic(self._ros, f"{base}/result", ROS1_RESULT_TYPE, reconnect_on_close=False)
        result.subscribe(self._on_ros1_result)
        self._topics["result"] = result

    def _on_close(self, *_args: Any) -> None:
        from exocal.robot.rosbridge import stop_reconnecting

        self._lost = True
        stop_reconnecting(self._ros)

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

    def close(self) -> None:
        from exocal.robot.rosbridge import stop_reconnecting

        ros, self._ros = self._ros, None
        if ros is None:
            return
        stop_reconnecting(ros)
        if ros.is_connected and not self._lost:
            for key, t in self._topics.items():
                with contextlib.suppress(Exception):
                    t.unsubscribe() if key == "result" else t.unadvertise()
            with contextlib.suppress(Exception):
                ros.close(timeout=2.0)
        self._lost = True
