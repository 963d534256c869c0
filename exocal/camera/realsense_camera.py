"""``realsense[:serial]``: an Intel RealSense colour stream (optional extra ``exocal[realsense]``).

The device's factory intrinsics of the colour stream become the capture's K/dist hint.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from exocal.errors import CameraError
from exocal.schema import CameraIntrinsics

FLUSH_FRAMES = 5


def import_sdk() -> Any:
    try:
        import pyrealsense2 as rs
    except ImportError:
        raise CameraError(
            "camera 'realsense': the RealSense SDK (pyrealsense2) is not installed; "
            "install it with: pip install 'exocal[realsense]'"
        ) from None
    return rs


class RealSenseCamera:
    def __init__(self, serial: str | None = None, width: int = 1920, height: int = 1080, fps: int = 30) -> None:
        rs = import_sdk()
        self.name = f"realsense:{serial}" if serial else "realsense"
        self._rs = rs
        self._pipe = rs.pipeline()
        cfg = rs.config()
        if serial:
            cfg.enable_device(serial)
        cfg.enable_stream(rs.stream.color, width, height, rs.format.bgr8, fps)
        try:
            profile = self._pipe.start(cfg)
        except RuntimeError as exc:
            raise CameraError(
                f"camera '{self.name}': could not start a {width}x{height} colour stream at {fps} fps ({exc}); "
                "is the camera plugged in (USB 3) and the serial right?"
            ) from None
        vp = profile.get_stream(rs.stream.color).as_video_stream_profile()
        intr = vp.get_intrinsics()
        self._size = (int(intr.width), int(intr.height))
        K = [[float(intr.fx), 0.0, float(intr.ppx)], [0.0, float(intr.fy), float(intr.ppy)], [0.0, 0.0, 1.0]]
        coeffs = [float(c) for c in intr.coeffs][:5]
        self._hint = CameraIntrinsics(K=K, dist=coeffs, image_size=self._size)

    @property
    def image_size(self) -> tuple[int, int]:
        return self._size

    def intrinsics_hint(self) -> CameraIntrinsics | None:
        return self._hint

    def grab(self) -> np.ndarray:
        for _ in range(FLUSH_FRAMES):  # drop frames queued before this call
            self._pipe.poll_for_frames()
        frames = self._pipe.wait_for_frames(5000)
        color = frames.get_color_frame()
        if not color:
            raise CameraError(f"camera '{self.name}': no colour frame within 5 s")
        return np.asanyarray(color.get_data()).copy()

    def close(self) -> None:
        self._pipe.stop()
