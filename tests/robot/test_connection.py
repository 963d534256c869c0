"""RosConnection with a fake roslibpy.Ros: lost for good on a closing socket, close undoes topics newest first."""

from __future__ import annotations

import pytest

from exocal.errors import RobotLinkError
from exocal.robot.connection import RosConnection, socket_open


class FakeProto:
    STATE_OPEN = 1

    def __init__(self) -> None:
        self.state = 1


class FakeFactory:
    def __init__(self) -> None:
        self._proto = FakeProto()
        self._stop = False


class FakeRos:
    def __init__(self) -> None:
        self.factory = FakeFactory()
        self.is_connected = True
        self.closed = False

    def close(self, timeout: float) -> None:
        self.closed = True


class FakeTopic:
    def __init__(self, name: str, log: list[str], fail: bool = False) -> None:
        self.name, self.log, self.fail = name, log, fail

    def unsubscribe(self) -> None:
        self.log.append(f"unsubscribe {self.name}")

    def unadvertise(self) -> None:
        self.log.append(f"unadvertise {self.name}")
        if self.fail:
            raise RuntimeError("socket gone")


def connected() -> tuple[RosConnection, FakeRos]:
    conn = RosConnection("127.0.0.1", 9090, "asyncio")
    conn.ros = FakeRos()
    return conn, conn.ros


def test_a_closing_socket_is_lost_for_good_and_stops_reconnects() -> None:
    conn, ros = connected()
    assert conn.is_connected and socket_open(ros) and conn.url == "ws://127.0.0.1:9090"
    ros.factory._proto.state = 2  # closing handshake started
    assert not conn.is_connected and conn.lost and ros.factory._stop
    ros.factory._proto.state = 1  # even if the socket came back: lost for good
    assert not conn.is_connected


def test_close_undoes_topics_newest_first_and_an_error_does_not_stop_it() -> None:
    conn, ros = connected()
    log: list[str] = []
    conn._topics = [(FakeTopic("state", log), "unsubscribe"), (FakeTopic("cmd", log, fail=True), "unadvertise")]
    conn.close()
    assert log == ["unadvertise cmd", "unsubscribe state"]
    assert ros.closed and conn.lost and conn.ros is None and not conn.is_connected
    conn.close()  # twice is fine


def test_close_after_a_lost_connection_sends_nothing() -> None:
    conn, ros = connected()
    log: list[str] = []
    conn._topics = [(FakeTopic("state", log), "unsubscribe")]
    conn.mark_lost()
    conn.close()
    assert log == [] and not ros.closed and ros.factory._stop


def test_refused_probe_names_host_and_port() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    conn = RosConnection("127.0.0.1", port, "asyncio")
    with pytest.raises(RobotLinkError, match=rf"connection refused by 127\.0\.0\.1:{port}"):
        conn.open(2.0, lambda why: f"never used: {why}", check_port=True)
    assert conn.ros is None


@pytest.mark.parametrize(
    ("port", "timeout_s", "expected"),
    [(0, 2.0, "port 1..65535, got 0"), (70000, 2.0, "port 1..65535, got 70000"), (9090, 0.0, "timeout > 0 s, got 0.0")],
)
def test_probe_refuses_a_port_or_timeout_out_of_range_before_connecting(
    port: int, timeout_s: float, expected: str
) -> None:
    from exocal.robot.connection import probe

    with pytest.raises(RobotLinkError, match=expected):
        probe("127.0.0.1", port, timeout_s)


@pytest.fixture
def silent_port():
    """A local port that accepts TCP connections and never answers the websocket handshake."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(4)
        yield s.getsockname()[1]


UNREACHABLE = r"could not connect to rosbridge at ws://127\.0\.0\.1:{port} within 0\.3 s \(.*\); is rosbridge_server"


@pytest.mark.parametrize("make", ["link", "publisher"])
def test_a_silent_rosbridge_gives_the_one_unreachable_message(silent_port: int, make: str) -> None:
    from exocal.robot.config import LinkConfig
    from exocal.robot.rosbridge import RosbridgeLink
    from exocal.robot.tf_publish import StaticTfPublisher

    client = (
        RosbridgeLink(LinkConfig(joint_names=("j1",), host="127.0.0.1", port=silent_port))
        if make == "link"
        else StaticTfPublisher("127.0.0.1", silent_port)
    )
    with pytest.raises(RobotLinkError, match=UNREACHABLE.format(port=silent_port)) as err:
        client.connect(0.3)
    assert "(see `host`, `port`, `timeout_s`)" in str(err.value)
    assert client.url == f"ws://127.0.0.1:{silent_port}" and not client.is_connected
    client.close()  # nothing to close: no error


def test_a_given_failure_message_replaces_the_default(silent_port: int) -> None:
    conn = RosConnection("127.0.0.1", silent_port, "asyncio")
    with pytest.raises(RobotLinkError, match=r"^TF: .+"):
        conn.open(0.3, lambda why: f"TF: {why}")
    assert conn.ros is None


def test_another_server_on_the_port_is_named_at_once() -> None:
    """An HTTP server where rosbridge should be: the websocket upgrade gets its 200/404, so the probe fails at once
    quoting it (roslibpy waited out the whole timeout, then blamed a missing rosbridge)."""
    import http.server
    import threading
    import time

    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)  # answers 501 to GET
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        port = server.server_address[1]
        conn = RosConnection("127.0.0.1", port, "asyncio")
        t0 = time.monotonic()
        with pytest.raises(RobotLinkError) as exc:
            conn.open(5.0, check_port=True)
        assert time.monotonic() - t0 < 2.0  # not the 5 s timeout
        msg = str(exc.value)
        assert f"ws://127.0.0.1:{port}: the server there is not a websocket server" in msg
        assert '(it answered "HTTP/1.0 501 Unsupported method' in msg and conn.ros is None
    finally:
        server.shutdown()
        server.server_close()
