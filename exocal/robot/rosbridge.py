"""RobotLink over rosbridge with roslibpy (imported lazily).

Safety: a command is published only while the websocket is open and no close event
has been seen. roslibpy queues messages sent while disconnected and replays them after
a reconnect, so on the first close event this link marks itself lost for good, stops
roslibpy's reconnect attempts and refuses every later command (all three in
:class:`~exocal.robot.connection.RosConnection`).
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import RobotLinkError
from exocal.robot.base import JointState
from exocal.robot.config import JOINT_STATE_TYPE, LinkConfig, joint_state_command, map_joint_state
from exocal.robot.connection import RosClient, RosConnection

#: This many measured-state messages refused (names or counts that do not fit), over REFUSED_SPAN_S at least, with
#: no good one, end the wait for the first state early: a robot publishing another arm's joints would only repeat
#: itself until the timeout. (A span, not a count alone: a gripper's driver may publish on the topic a moment before
#: the arm's does.)
REFUSED_STATES = 5
REFUSED_SPAN_S = 2.0


class RosbridgeLink(RosClient):
    """Measured joints from ``config.state_topic``; commands to ``config.command_topic``."""

    def __init__(self, config: LinkConfig, read_only: bool = False) -> None:
        self.config = config
        self.read_only = read_only  # True: never advertise or publish commands (manual capture)
        self.stale_s = config.stale_s
        self._conn = RosConnection(config.host, config.port, config.transport)
        self._command_topic: Any = None
        self._state: JointState | None = None
        self._state_error: str | None = None
        self._n_refused = 0  # state messages refused before the first one taken
        self._first_refused_s: float | None = None  # when the first and the last of them came [monotonic s]
        self._last_refused_s = 0.0
        self._n_state_msgs = 0
        self._got_state = threading.Event()
        self._lock = threading.Lock()

    def connect(self, timeout_s: float) -> None:
        self._conn.open(timeout_s, check_port=True)
        self._conn.subscribe(self.config.state_topic_full, JOINT_STATE_TYPE, self._on_state, queue_length=1)
        if self.read_only:
            return
        self._command_topic = self._conn.advertise(self.config.command_topic_full, JOINT_STATE_TYPE, queue_size=1)

    def _on_state(self, msg: dict[str, Any]) -> None:
        now = time.monotonic()
        try:
            q = map_joint_state(msg.get("name"), msg.get("position") or [], self.config.joint_names)
        except (ValueError, TypeError) as exc:
            self._state_error = str(exc)
            self._n_refused += 1
            if self._first_refused_s is None:
                self._first_refused_s = now
            self._last_refused_s = now
            return
        with self._lock:
            self._state = JointState(q, now)
            self._n_state_msgs += 1
        self._got_state.set()

    def wait_for_state(self, timeout_s: float) -> JointState:
        t_end = time.monotonic() + timeout_s
        while not self._got_state.wait(max(0.0, min(0.1, t_end - time.monotonic()))):
            now = time.monotonic()
            first, last = self._first_refused_s, self._last_refused_s
            if self._n_refused >= REFUSED_STATES and first is not None and last - first >= REFUSED_SPAN_S:
                raise RobotLinkError(  # refused for 2 s on end: a burst before the arm's driver starts is waited out
                    f"the measured joint state on {self.config.state_topic_full} from {self.url} does not fit: "
                    f"{self._n_refused} messages refused over {last - first:.1f} s, the last: {self._state_error}"
                )
            if now >= t_end:
                break
        if not self._got_state.is_set():
            why = f"; last message refused: {self._state_error}" if self._state_error else ""
            raise RobotLinkError(
                f"no measured joint state on {self.config.state_topic_full} ({JOINT_STATE_TYPE}) from {self.url} "
                f"within {timeout_s:.1f} s{why} (see `state_topic`, `namespace`, `state_timeout_s`)"
            )
        st = self.latest_state()
        assert st is not None  # set before the event
        return st

    def latest_state(self) -> JointState | None:
        with self._lock:
            return self._state

    def send_positions(self, q_rad: ArrayLike) -> None:
        import roslibpy

        q = np.asarray(q_rad, dtype=np.float64).reshape(-1)
        n = len(self.config.joint_names)
        if q.size != n or not np.all(np.isfinite(q)):
            raise RobotLinkError(f"refused command: expected {n} finite joint positions [rad], got {q.tolist()}")
        if self.read_only or self._command_topic is None:
            raise RobotLinkError("refused command: this link is read-only (manual capture)")
        if not self.is_connected:
            raise RobotLinkError(f"lost the connection to rosbridge at {self.url}: command not sent")
        self._command_topic.publish(roslibpy.Message(joint_state_command(self.config.joint_names, q)))
        # Return only once the frame is in the socket (see RosConnection.wait_handed_over): the driver's
        # schedule then spaces the frames as they leave this process, not as they were queued.
        if not self._conn.wait_handed_over(self.stale_s):
            raise RobotLinkError(
                f"a command to {self.url} was not handed to the socket within {self.stale_s:.2f} s "
                "(this process's network thread is starved: machine overloaded); stopped publishing"
            )
