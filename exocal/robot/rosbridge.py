"""RobotLink over rosbridge with roslibpy (imported lazily).

Safety: a command is published only while the websocket is open and no close event
has been seen. roslibpy queues messages sent while disconnected and replays them after
a reconnect, so on the first close event this link marks itself lost for good, stops
roslibpy's reconnect attempts and refuses every later command.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import RobotLinkError
from exocal.robot.base import JointState
from exocal.robot.config import JOINT_STATE_TYPE, LinkConfig, joint_state_command, map_joint_state


def make_ros(host: str, port: int, transport: str | None) -> Any:
    """A ``roslibpy.Ros`` on ``transport`` (2.1+ kwarg; older roslibpy only has its default transport)."""
    import roslibpy

    if transport is None:
        return roslibpy.Ros(host=host, port=port)
    try:
        return roslibpy.Ros(host=host, port=port, transport=transport)
    except TypeError:  # roslibpy < 2.1: no transport kwarg
        return roslibpy.Ros(host=host, port=port)


def stop_reconnecting(ros: Any) -> None:
    """Keep roslibpy from reconnecting (and replaying queued messages) after a lost connection."""
    factory = getattr(ros, "factory", None)
    if factory is None:
        return
    if hasattr(factory, "stopTrying"):  # twisted ReconnectingClientFactory
        factory.stopTrying()
    if hasattr(factory, "_stop"):  # roslibpy asyncio factory
        factory._stop = True


def _socket_open(ros: Any) -> bool:
    """False as soon as the websocket left the OPEN state (autobahn protocol state, when visible)."""
    proto = getattr(getattr(ros, "factory", None), "_proto", None)
    state = getattr(proto, "state", None)
    open_state = getattr(proto, "STATE_OPEN", None)
    return state is None or open_state is None or state == open_state


def probe(host: str, port: int, timeout_s: float) -> None:
    """Fail at once on a refused or unresolvable address (roslibpy would retry for the whole timeout)."""
    url, where = f"ws://{host}:{port}", f"{host}:{port}"
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except ConnectionRefusedError:
        raise RobotLinkError(
            f"could not connect to rosbridge at {url}: connection refused by {where} "
            "(nothing listens there); is rosbridge_server running? (see `host`, `port`)"
        ) from None
    except socket.gaierror as exc:
        raise RobotLinkError(
            f"could not connect to rosbridge at {url}: unknown host '{host}' ({exc}); see `host`"
        ) from None
    except OSError as exc:  # timeout, unreachable network: same message as roslibpy's timeout
        raise RobotLinkError(
            f"could not connect to rosbridge at {url} within {timeout_s:.1f} s ({exc}); "
            "is rosbridge_server running there? (see `host`, `port`, `timeout_s`)"
        ) from None


class RosbridgeLink:
    """Measured joints from ``config.state_topic``; commands to ``config.command_topic``."""

    def __init__(self, config: LinkConfig, read_only: bool = False) -> None:
        self.config = config
        self.read_only = read_only  # True: never advertise or publish commands (manual capture)
        self.stale_s = config.stale_s
        self._ros: Any = None
        self._state_topic: Any = None
        self._command_topic: Any = None
        self._state: JointState | None = None
        self._state_error: str | None = None
        self._n_state_msgs = 0
        self._lost = False
        self._got_state = threading.Event()
        self._lock = threading.Lock()

    @property
    def url(self) -> str:
        return f"ws://{self.config.host}:{self.config.port}"

    @property
    def is_connected(self) -> bool:
        if self._ros is None or self._lost or not self._ros.is_connected:
            return False
        if not _socket_open(self._ros):  # closing handshake started: lost, even before roslibpy's close event
            self._on_close()
            return False
        return True

    def _probe(self, timeout_s: float) -> None:
        probe(self.config.host, self.config.port, timeout_s)

    def connect(self, timeout_s: float) -> None:
        import roslibpy

        t0 = time.monotonic()
        self._probe(timeout_s)
        try:
            self._ros = make_ros(self.config.host, self.config.port, self.config.transport)
            self._ros.run(timeout=max(0.1, timeout_s - (time.monotonic() - t0)))  # one timeout for both
        except (roslibpy.core.RosTimeoutError, OSError) as exc:
            if self._ros is not None:
                stop_reconnecting(self._ros)
            self._ros = None
            raise RobotLinkError(
                f"could not connect to rosbridge at {self.url} within {timeout_s:.1f} s ({exc}); "
                "is rosbridge_server running there? (see `host`, `port`, `timeout_s`)"
            ) from None
        self._ros.on("close", self._on_close)
        self._state_topic = roslibpy.Topic(
            self._ros, self.config.state_topic_full, JOINT_STATE_TYPE, queue_length=1, reconnect_on_close=False
        )
        self._state_topic.subscribe(self._on_state)
        if self.read_only:
            return
        self._command_topic = roslibpy.Topic(
            self._ros, self.config.command_topic_full, JOINT_STATE_TYPE, queue_size=1, reconnect_on_close=False
        )
        self._command_topic.advertise()

    def _on_close(self, *_args: Any) -> None:
        self._lost = True
        stop_reconnecting(self._ros)

    def _on_state(self, msg: dict[str, Any]) -> None:
        now = time.monotonic()
        try:
            q = map_joint_state(msg.get("name"), msg.get("position") or [], self.config.joint_names)
        except (ValueError, TypeError) as exc:
            self._state_error = str(exc)
            return
        with self._lock:
            self._state = JointState(q, now)
            self._n_state_msgs += 1
        self._got_state.set()

    def wait_for_state(self, timeout_s: float) -> JointState:
        if not self._got_state.wait(timeout_s):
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

    def close(self) -> None:
        ros, self._ros = self._ros, None
        if ros is None:
            return
        stop_reconnecting(ros)
        if ros.is_connected and not self._lost:
            for topic, op in ((self._command_topic, "unadvertise"), (self._state_topic, "unsubscribe")):
                if topic is not None:
                    getattr(topic, op)()
            with contextlib.suppress(Exception):  # closing a dead socket must not hide the real error
                ros.close(timeout=2.0)
        self._lost = True
