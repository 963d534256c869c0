"""The preview page's HTTP endpoints, fetched with urllib from a server on a free port."""

from __future__ import annotations

import json
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest
from board_images import K, board_pose, synthetic_image

from exocal import boards
from exocal.cli.preview_loop import PublishingCamera, run_loop
from exocal.cli.preview_server import PreviewServer, PreviewState
from exocal.errors import ExocalError
from exocal.preview.live import PreviewProcessor

SPEC = boards.load_board("coarse-3x3-arm1")


def get(url: str) -> tuple[str, bytes]:
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.headers["Content-Type"], r.read()


class Grabber:
    def __init__(self) -> None:
        self.rng = np.random.default_rng(5)
        self.n = 0

    def grab(self) -> np.ndarray:
        self.n += 1
        return synthetic_image([(SPEC, board_pose(0.04 * (self.n % 3 - 1), 0.3))], self.rng)


def test_endpoints_serve_page_frame_coverage_and_stats() -> None:
    state = PreviewState("fake", "coarse-3x3-arm1")
    with PreviewServer(state, port=0) as srv:
        assert srv.host == "127.0.0.1"
        ctype, page = get(srv.url)
        assert ctype.startswith("text/html") and b'id="frame"' in page and b"coarse-3x3-arm1" in page
        assert json.loads(get(srv.url + "stats.json")[1]) == {"frame": None}  # nothing grabbed yet
        res = run_loop(Grabber().grab, PreviewProcessor(SPEC, K, np.zeros(5)), state, True, max_frames=3)
        assert res.frames == 3
        stats = json.loads(get(srv.url + "stats.json")[1])
        assert stats["frame"] == 2 and stats["stats"]["n_markers"] == len(SPEC.ids)
        assert stats["stats"]["distance_m"] == pytest.approx(0.42, abs=0.02)
        assert stats["coverage"]["frames"] == 3
        ctype, jpg = get(srv.url + "frame.jpg?n=2")
        assert ctype == "image/jpeg"
        assert cv2.imdecode(np.frombuffer(jpg, np.uint8), cv2.IMREAD_COLOR).shape == (600, 800, 3)
        ctype, png = get(srv.url + "coverage.png")
        assert ctype == "image/png" and cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR) is not None
        with urllib.request.urlopen(srv.url + "stream.mjpg", timeout=10) as r:
            assert r.headers["Content-Type"].startswith("multipart/x-mixed-replace")
            assert r.read(7) == b"--frame"
        with pytest.raises(urllib.error.HTTPError) as e:
            get(srv.url + "nope")
        assert e.value.code == 404


def test_a_page_closed_mid_download_prints_nothing(capfd) -> None:
    """A tab closed while a frame is sent (the socket reset) is no error of exocal's: no traceback on the terminal."""
    import socket
    import struct
    import time

    state = PreviewState("fake", "coarse-3x3-arm1")
    state.frame_jpg = b"x" * 16_000_000  # more than the socket buffers hold: the write meets the reset
    with PreviewServer(state, port=0) as srv:
        for _ in range(3):
            s = socket.create_connection((srv.host, srv.port))
            s.sendall(b"GET /frame.jpg HTTP/1.1\r\nHost: x\r\n\r\n")
            s.recv(1024)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))  # close with a reset
            s.close()
        time.sleep(0.5)
        assert get(srv.url + "stats.json")[1]  # still serving
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception occurred" not in err, err


@pytest.mark.parametrize("host", ["10.255.255.1", "nohost.invalid"])
def test_an_address_not_of_this_machine_asks_for_another_address_not_port(host: str) -> None:
    with pytest.raises(ExocalError, match=r"cannot listen on .*: bind an address of this machine"):
        PreviewServer(PreviewState("fake", "b"), port=0, host=host)


def test_port_in_use_is_a_one_line_error() -> None:
    state = PreviewState("fake", "b")
    with PreviewServer(state, port=0) as srv, pytest.raises(ExocalError, match=r"cannot listen on 127\.0\.0\.1"):
        PreviewServer(state, port=srv.port)


def test_publishing_camera_shows_what_capture_grabs() -> None:
    state = PreviewState("fake", "b")
    g = Grabber()
    g.name = "fake"  # type: ignore[attr-defined]
    g.image_size = (800, 600)  # type: ignore[attr-defined]
    g.close = lambda: None  # type: ignore[attr-defined]
    cam = PublishingCamera(g, PreviewProcessor(SPEC, K, np.zeros(5)), state, True)
    img = cam.grab()
    assert img.shape == (600, 800, 3) and cam.image_size == (800, 600)
    assert json.loads(state.snapshot()[2])["frame"] == 0
