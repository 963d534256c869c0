"""``opencv:<index|path|url>``: any source cv2.VideoCapture opens (USB camera, video file, stream)."""

from __future__ import annotations

import time

import numpy as np

from exocal.errors import CameraError
from exocal.schema import CameraIntrinsics

#: Frames grabbed and thrown away before each capture: drivers buffer a few old frames.
FLUSH_FRAMES = 5


class OpenCVCamera:
    """A cv2.VideoCapture; :meth:`grab` flushes buffered frames so the image is taken after the call."""

    def __init__(self, source: str, flush_frames: int = FLUSH_FRAMES, timeout_s: float = 5.0) -> None:
        import cv2

        self.name = f"opencv:{source}"
        self.flush_frames = flush_frames
        self.timeout_s = timeout_s
        target: int | str = int(source) if source.strip().isdigit() else source
        self._cap = cv2.VideoCapture(target)
        if not self._cap.isOpened():
            raise CameraError(
                f"camera '{self.name}': cv2.VideoCapture could not open {target!r} "
                "(expected a device index such as opencv:0, a video file path or a stream URL)"
            )
        self._is_file = isinstance(target, str) and "://" not in target
        first = self._read()
        self._size = (int(first.shape[1]), int(first.shape[0]))
        self._pending: np.ndarray | None = first if self._is_file else None

    @property
    def image_size(self) -> tuple[int, int]:
        return self._size

    def intrinsics_hint(self) -> CameraIntrinsics | None:
        return None

    def _read(self) -> np.ndarray:
        t0 = time.monotonic()
        while True:
            ok, frame = self._cap.read()
            if ok and frame is not None:
                return frame if frame.ndim == 3 else np.repeat(frame[:, :, None], 3, axis=2)
            if self._is_file or time.monotonic() - t0 > self.timeout_s:
                raise CameraError(f"camera '{self.name}': no frame (end of file or device stopped delivering)")
            time.sleep(0.01)

    def grab(self) -> np.ndarray:
        if self._pending is not None:  # a video file: frames are never stale, use them in order
            frame, self._pending = self._pending, None
            return frame
        if not self._is_file:
            for _ in range(self.flush_frames):
                self._cap.grab()
        frame = self._read()
        if (frame.shape[1], frame.shape[0]) != self._size:
            raise CameraError(f"camera '{self.name}': frame size changed from {self._size} to {frame.shape[1::-1]}")
        return frame

    def close(self) -> None:
        self._cap.release()
