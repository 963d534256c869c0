"""One rosbridge connection (roslibpy, imported lazily): set-up, topics, "lost for good", close.

Shared by :class:`~exocal.robot.rosbridge.RosbridgeLink`, the FollowJointTrajectory client
(:mod:`exocal.robot.fjt_client`), the TF listener (:mod:`exocal.robot.tf_listener`) and the static TF
publisher (:mod:`exocal.robot.tf_publish`), each a :class:`RosClient` holding its own :class:`RosConnection`.

Safety: roslibpy queues messages sent while disconnected and replays them after a reconnect, so on
the first close event (or as soon as the websocket leaves the OPEN state) a connection marks itself
lost for good, stops roslibpy's reconnect attempts, and its owner refuses every later command.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

from exocal.errors import RobotLinkError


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


def socket_open(ros: Any) -> bool:
    """False as soon as the websocket left the OPEN state (autobahn protocol state, when visible)."""
    proto = getattr(getattr(ros, "factory", None), "_proto", None)
    state = getattr(proto, "state", None)
    open_state = getattr(proto, "STATE_OPEN", None)
    return state is None or open_state is None or state == open_state


def unreachable(url: str, timeout_s: float, reason: str) -> str:
    """The message of a rosbridge at ``url`` that did not answer within ``timeout_s`` [s] (``reason``: why)."""
    return (
        f"could not connect to rosbridge at {url} within {timeout_s:.1f} s ({reason}); "
        "is rosbridge_server running there? (see `host`, `port`, `timeout_s`)"
    )


#: A websocket opening handshake (RFC 6455 4.1): its answer tells rosbridge from another server on the port.
_HANDSHAKE = (
    "GET / HTTP/1.1\r\nHost: {where}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
    "Sec-WebSocket-Key: ZXhvY2FsIHByb2JlIGtleQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
)


def _answer(sock: socket.socket, where: str) -> str | None:
    """The status line a websocket upgrade request gets ('HTTP/1.1 101 ...' from rosbridge); None when the peer
    says nothing in time or hangs up without a word (left to roslibpy's own timeout)."""
    try:
        sock.sendall(_HANDSHAKE.format(where=where).encode())
        data = b""
        while b"\r\n" not in data and len(data) < 512:
            block = sock.recv(512)
            if not block:
                break
            data += block
    except OSError:
        return None
    line = data.split(b"\r\n", 1)[0].decode("latin-1").strip()
    return line or None


def probe(host: str, port: int, timeout_s: float) -> None:
    """Fail at once on a refused or unresolvable address (roslibpy would retry for the whole timeout), and on
    a server there that answers a websocket upgrade with anything but 101 (another service on the port)."""
    url, where = f"ws://{host}:{port}", f"{host}:{port}"
    if not 1 <= port <= 65535:
        raise RobotLinkError(f"could not connect to rosbridge at {url}: expected a TCP port 1..65535, got {port}")
    if not timeout_s > 0:
        raise RobotLinkError(f"could not connect to rosbridge at {url}: expected a timeout > 0 s, got {timeout_s}")
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            status = _answer(sock, where)
        if status is not None and not (status.startswith("HTTP/") and status.split()[1:2] == ["101"]):
            raise RobotLinkError(
                f"could not connect to rosbridge at {url}: the server there is not a websocket server "
                f"(it answered {status[:80]!r} to the upgrade); is rosbridge_server on another port? (see `port`)"
            )
    except ConnectionRefusedError:
        raise RobotLinkError(
            f"could not connect to rosbridge at {url}: connection refused by {where} "
            "(nothing listens there); is rosbridge_server running? (see `host`, `port`)"
        ) from None
    except socket.gaierror as exc:
        raise RobotLinkError(
            f"could not connect to rosbridge at {url}: unknown host '{host}' ({exc}); see `host`"
        ) from None
    except OSError as exc:  # timeout, unreachable network: the same message as roslibpy's timeout
        raise RobotLinkError(unreachable(url, timeout_s, str(exc))) from None


class RosConnection:
    """``ws://host:port`` through roslibpy; the topics it made are closed with it."""

    def __init__(self, host: str, port: int, transport: str | None) -> None:
        self.host, self.port, self.transport = host, port, transport
        self.ros: Any = None
        self.lost = False
        self._topics: list[tuple[Any, str]] = []  # (topic, the op that undoes it)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    @property
    def is_connected(self) -> bool:
        if self.ros is None or self.lost or not self.ros.is_connected:
            return False
        if not socket_open(self.ros):  # closing handshake started: lost, even before roslibpy's close event
            self.mark_lost()
            return False
        return True

    def mark_lost(self, *_args: Any) -> None:
        """Lost for good (roslibpy's close event): no reconnect, no replay."""
        self.lost = True
        stop_reconnecting(self.ros)

    def open(self, timeout_s: float, failure: Callable[[str], str] | None = None, check_port: bool = False) -> None:
        """Connect within ``timeout_s`` (one budget for the ``probe`` and roslibpy); RobotLinkError
        with ``failure(reason)`` (default: :func:`unreachable`) when that fails; ``check_port``: :func:`probe` first."""
        import roslibpy

        t0 = time.monotonic()
        if check_port:
            probe(self.host, self.port, timeout_s)
        try:
            self.ros = make_ros(self.host, self.port, self.transport)
            self.ros.run(timeout=max(0.1, timeout_s - (time.monotonic() - t0)) if check_port else timeout_s)
        except (roslibpy.core.RosTimeoutError, OSError) as exc:
            if self.ros is not None:
                stop_reconnecting(self.ros)
            self.ros = None
            reason = str(exc)
            raise RobotLinkError(failure(reason) if failure else unreachable(self.url, timeout_s, reason)) from None
        self.ros.on("close", self.mark_lost)

    def _topic(self, name: str, msg_type: str, undo: str, **kw: Any) -> Any:
        import roslibpy

        topic = roslibpy.Topic(self.ros, name, msg_type, reconnect_on_close=False, **kw)
        self._topics.append((topic, undo))
        return topic

    def subscribe(self, name: str, msg_type: str, callback: Callable[[Any], None], **kw: Any) -> Any:
        topic = self._topic(name, msg_type, "unsubscribe", **kw)
        topic.subscribe(callback)
        return topic

    def advertise(self, name: str, msg_type: str, **kw: Any) -> Any:
        topic = self._topic(name, msg_type, "unadvertise", **kw)
        topic.advertise()
        return topic

    def wait_handed_over(self, timeout_s: float) -> bool:
        """Block until roslibpy's network thread has run everything queued before this call (e.g. the
        publish just made: its frame is then in the socket), at most ``timeout_s``; whether it did.

        roslibpy publishes from any thread by queueing the frame onto its event loop (asyncio:
        ``call_soon_threadsafe``; twisted: ``callFromThread``), which runs the queue in order; a callback
        queued after the publish (``Ros.call_later(0, ...)``) runs once the frame was handed to the socket.
        A caller that waits for it never has more than one frame queued: when that thread is starved (a
        busy, GIL-holding process), frames cannot pile up and then leave back to back.
        """
        ros = self.ros
        if ros is None:
            return False
        done = threading.Event()
        ros.call_later(0, done.set)
        return done.wait(timeout_s)

    def close(self) -> None:
        """Undo the topics (newest first) and close, unless already lost; lost for good afterwards."""
        ros, self.ros = self.ros, None
        if ros is None:
            return
        stop_reconnecting(ros)
        if ros.is_connected and not self.lost:
            for topic, undo in reversed(self._topics):
                with contextlib.suppress(Exception):  # closing a dead socket must not hide the real error
                    getattr(topic, undo)()
            with contextlib.suppress(Exception):
                ros.close(timeout=2.0)
        self._topics.clear()
        self.lost = True


class RosClient:
    """What every rosbridge client here shares: its own :class:`RosConnection` (``_conn``), its URL,
    whether it is connected, and closing it."""

    _conn: RosConnection

    @property
    def url(self) -> str:
        return self._conn.url

    @property
    def is_connected(self) -> bool:
        return self._conn.is_connected

    def close(self) -> None:
        self._conn.close()
