"""The live-preview page over HTTP (stdlib ``http.server`` on a thread), bound to 127.0.0.1 by default.

Routes: ``/`` the page, ``/frame.jpg`` the latest annotated frame, ``/coverage.png`` the
coverage map, ``/stats.json`` the numbers, ``/stream.mjpg`` the frames as an MJPEG stream.
The page polls ``/stats.json`` and reloads the two pictures when the frame number changes,
so it works in any browser, over an SSH tunnel (``ssh -L 8765:localhost:8765 lab-pc``).
"""

from __future__ import annotations

import json
import socket
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import cv2
import numpy as np

from exocal.errors import ExocalError

PAGE = """<!doctype html>
<html><head><meta charset="utf-8"><title>exocal preview</title>
<style>
body{font-family:sans-serif;background:#1e1e1e;color:#eee;margin:12px}
#frame{max-width:100%;border:1px solid #555}
table{border-collapse:collapse;margin:8px 0}td{padding:2px 10px}td.k{color:#aaa}
#hint{color:#ffd75e}
</style></head><body>
<h3>exocal preview &mdash; <span id="camera">__CAMERA__</span>, board <span id="board">__BOARD__</span></h3>
<div><img id="frame" alt="live frame" src="frame.jpg?n=0"></div>
<table>
<tr><td class="k">frame</td><td id="n">-</td></tr>
<tr><td class="k">markers</td><td id="markers">-</td></tr>
<tr><td class="k">marker size [px]</td><td id="marker_px">-</td></tr>
<tr><td class="k">distance [m]</td><td id="distance_m">-</td></tr>
<tr><td class="k">reprojection residual [px]</td><td id="residual_px">-</td></tr>
<tr><td class="k">tilt [deg]</td><td id="tilt_deg">-</td></tr>
<tr><td class="k">coverage</td><td id="coverage">-</td></tr>
<tr><td class="k">intrinsics</td><td id="intrinsics">-</td></tr>
</table>
<div id="hint"></div>
<h4>coverage: image cells and tilt bins seen so far</h4>
<img id="coverage_map" alt="coverage map" src="coverage.png?n=0">
<script>
let last = -1;
function show(v){return v === null || v === undefined ? "-" : v;}
async function tick(){
  try{
    const r = await fetch("stats.json", {cache: "no-store"});
    const s = await r.json();
    if (s.frame !== null && s.frame !== last){
      last = s.frame;
      document.getElementById("frame").src = "frame.jpg?n=" + s.frame;
      document.getElementById("coverage_map").src = "coverage.png?n=" + s.frame;
      const st = s.stats;
      document.getElementById("n").textContent = s.frame;
      document.getElementById("markers").textContent = st.n_markers;
      document.getElementById("marker_px").textContent = show(st.marker_px);
      document.getElementById("distance_m").textContent = show(st.distance_m);
      document.getElementById("residual_px").textContent = show(st.residual_px);
      document.getElementById("tilt_deg").textContent = show(st.tilt_deg);
      const c = s.coverage;
      document.getElementById("coverage").textContent = c.image_cells + "/" + c.image_cells_total +
        " image cells, " + c.tilt_bins + " tilt bins, " + c.frames + " poses";
      document.getElementById("intrinsics").textContent = s.intrinsics;
      document.getElementById("hint").textContent = c.hint;
    }
  }catch(e){ document.getElementById("hint").textContent = "preview stopped"; }
  setTimeout(tick, __POLL_MS__);
}
tick();
</script></body></html>
"""

_BLANK = cv2.imencode(".png", np.full((8, 8, 3), 40, dtype=np.uint8))[1].tobytes()


class PreviewState:
    """The latest frame, coverage map and numbers, shared between the camera loop and the server threads."""

    def __init__(self, camera: str, board: str, poll_ms: int = 250, jpeg_quality: int = 80) -> None:
        self.page = (
            PAGE.replace("__CAMERA__", _html(camera))
            .replace("__BOARD__", _html(board))
            .replace("__POLL_MS__", str(poll_ms))
        )
        self.jpeg_quality = jpeg_quality
        self._cond = threading.Condition()
        self.frame_jpg: bytes = _BLANK
        self.coverage_png: bytes = _BLANK
        self.stats: dict[str, Any] = {"frame": None}
        self.version = 0
        self.closed = False

    def publish(self, annotated_bgr: np.ndarray, coverage_bgr: np.ndarray, stats: dict[str, Any]) -> None:
        ok1, jpg = cv2.imencode(".jpg", annotated_bgr, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        ok2, png = cv2.imencode(".png", coverage_bgr)
        if not (ok1 and ok2):
            raise ExocalError("preview: could not encode the frame (empty image?)")
        with self._cond:
            self.frame_jpg, self.coverage_png, self.stats = jpg.tobytes(), png.tobytes(), dict(stats)
            self.version += 1
            self._cond.notify_all()

    def snapshot(self) -> tuple[bytes, bytes, bytes, int]:
        with self._cond:
            return self.frame_jpg, self.coverage_png, json.dumps(self.stats).encode(), self.version

    def wait_newer(self, version: int, timeout_s: float) -> int:
        with self._cond:
            self._cond.wait_for(lambda: self.version != version or self.closed, timeout=timeout_s)
            return self.version

    def close(self) -> None:
        with self._cond:
            self.closed = True
            self._cond.notify_all()


def _html(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _handler(state: PreviewState) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:
            pass  # quiet: the terminal shows the capture / preview output

        def _send(self, body: bytes, ctype: str) -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self) -> None:
            try:
                self._get()
            except (BrokenPipeError, ConnectionResetError):  # the page closed mid-download: nothing to tell
                self.close_connection = True

        def _get(self) -> None:
            path = self.path.split("?", 1)[0]
            frame, cov, stats, _ = state.snapshot()
            if path in ("/", "/index.html"):
                self._send(state.page.encode(), "text/html; charset=utf-8")
            elif path == "/frame.jpg":
                self._send(frame, "image/jpeg" if frame is not _BLANK else "image/png")
            elif path == "/coverage.png":
                self._send(cov, "image/png")
            elif path == "/stats.json":
                self._send(stats, "application/json")
            elif path == "/stream.mjpg":
                self._stream()
            else:
                self.send_error(HTTPStatus.NOT_FOUND, "routes: / /frame.jpg /coverage.png /stats.json /stream.mjpg")

        def _stream(self) -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            version = -1
            try:
                while not state.closed:
                    version = state.wait_newer(version, 1.0)
                    frame, _, _, version = state.snapshot()
                    self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n" % len(frame))
                    self.wfile.write(frame + b"\r\n")
            except (BrokenPipeError, ConnectionResetError):
                return

    return Handler


class PreviewServer:
    """``with PreviewServer(state, port) as srv:`` serves the page on a daemon thread until the block ends."""

    def __init__(self, state: PreviewState, port: int = 8765, host: str = "127.0.0.1") -> None:
        self.state = state
        try:
            self.httpd = ThreadingHTTPServer((host, port), _handler(state))
        except OSError as exc:
            import errno

            address = exc.errno == errno.EADDRNOTAVAIL or isinstance(exc, socket.gaierror)
            fix = (
                "bind an address of this machine (127.0.0.1, or one `ip addr` lists)"
                if address
                else ("pick another port (0 = any free one)")
            )
            raise ExocalError(f"preview: cannot listen on {host}:{port} ({exc.strerror or exc}): {fix}") from None
        self.httpd.daemon_threads = True
        self.host, self.port = host, int(self.httpd.server_address[1])
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="exocal-preview", daemon=True)

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    def __enter__(self) -> PreviewServer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.state.close()
        self.httpd.shutdown()
        self.httpd.server_close()
        self._thread.join(timeout=5.0)
