"""``opencv:<index|path|url>``: any source cv2.VideoCapture opens (USB camera, video file, stream).

A live source (a device or a stream URL) is read on a thread of its own as fast as it delivers, so no
frame waits in a driver's or a stream's buffer: :meth:`OpenCVCamera.grab` returns a frame that arrived
after the call (the ``flush_frames``-th one), never one queued while the arm was still moving. A stream
read on demand would hand out its oldest queued frame, seconds old. A video file is read in order.
"""

from __future__ import annotations

import os
import stat
import threading
import time

import numpy as np

from exocal.errors import CameraError, SourceEndedError
from exocal.schema import CameraIntrinsics
from exocal.vision.opencv_log import opencv_log_below

#: A grab returns the frame that arrived this many frames after the call (exposed after it, with the latency
#: of a USB camera's or a stream's pipeline).
FLUSH_FRAMES = 5


class OpenCVCamera:
    """A cv2.VideoCapture; :meth:`grab` returns a frame that arrived after the call."""

    def __init__(self, source: str, flush_frames: int = FLUSH_FRAMES, timeout_s: float = 5.0) -> None:
        import cv2

        self.name = f"opencv:{source}"
        self.flush_frames = flush_frames
        self.timeout_s = timeout_s
        target: int | str = int(source) if source.strip().isdigit() else source
        # a video file (or an image sequence, img_%03d.png) is read in order; a device (/dev/video0) is live
        self._is_file = isinstance(target, str) and "://" not in target and not _is_device(target)
        with opencv_log_below():  # a missing device or stream: exocal's one line, not OpenCV's warnings too
            if isinstance(target, str) and "://" in target:  # a stream that stalls fails within the timeout, not
                ms = int(1000 * timeout_s)  # after ffmpeg's own 30 s (a device's backend, V4L2, takes no such
                params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms]  # parameters)
                self._cap = cv2.VideoCapture(target, cv2.CAP_ANY, params)
            else:
                self._cap = cv2.VideoCapture(target)
            if not self._cap.isOpened():
                raise CameraError(
                    f"camera '{self.name}': cv2.VideoCapture could not open {target!r} "
                    "(expected a device index such as opencv:0, a video file path or a stream URL)"
                )
            first = self._read()
        self._size = (int(first.shape[1]), int(first.shape[0]))
        self._pending: np.ndarray | None = first if self._is_file else None
        self._latest, self._count = first, 0
        self._error: str | None = None
        self._arrived = threading.Condition()
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None
        self._reading = not self._is_file  # the reader thread runs (it releases the capture if close() cannot)
        self._abandoned = False
        if not self._is_file:
            self._reader = threading.Thread(target=self._read_live, name=f"exocal {self.name}", daemon=True)
            self._reader.start()

    @property
    def image_size(self) -> tuple[int, int]:
        return self._size

    def intrinsics_hint(self) -> CameraIntrinsics | None:
        return None

    def _read(self) -> np.ndarray:
        """The next frame as BGR (H, W, 3), read here (a file, or a live source before its reader starts)."""
        t0 = time.monotonic()
        while True:
            ok, frame = self._cap.read()
            if ok and frame is not None:
                return _bgr(frame)
            if self._is_file:
                raise SourceEndedError(f"camera '{self.name}': no frame (end of file)")
            if time.monotonic() - t0 > self.timeout_s:
                raise CameraError(f"camera '{self.name}': no frame (end of file or device stopped delivering)")
            time.sleep(0.01)

    def _read_live(self) -> None:
        """The reader thread: every frame as it arrives, kept as the latest; a source silent for the timeout
        ends it with an error for :meth:`grab` to raise."""
        try:
            self._read_until_stopped()
        finally:
            with self._arrived:
                self._reading = False
                if self._abandoned:  # close() gave up waiting for this read: the capture is released here
                    self._cap.release()

    def _read_until_stopped(self) -> None:
        silent_since: float | None = None
        while not self._stop.is_set():
            ok, frame = self._cap.read()  # (OpenCV's log level is the process's: not held down from this thread)
            now = time.monotonic()
            with self._arrived:
                if ok and frame is not None:
                    self._latest, self._count, silent_since = _bgr(frame), self._count + 1, None
                    self._arrived.notify_all()
                    continue
                silent_since = now if silent_since is None else silent_since
                if now - silent_since > self.timeout_s:
                    self._error = self._silent()
                    self._arrived.notify_all()
                    return
            time.sleep(0.01)

    def _silent(self) -> str:
        return f"camera '{self.name}': no frame for {self.timeout_s:g} s (device stopped delivering)"

    def grab(self) -> np.ndarray:
        if self._pending is not None:  # a video file: frames are never stale, use them in order
            frame, self._pending = self._pending, None
            return frame
        if self._is_file:
            frame = self._read()
        else:
            with self._arrived:
                want = self._count + self.flush_frames
                while self._count < want:
                    if self._error is not None:
                        raise CameraError(self._error)
                    seen = self._count
                    self._arrived.wait(self.timeout_s)
                    if self._count == seen and self._error is None:
                        raise CameraError(self._silent())
                frame = self._latest
        if (frame.shape[1], frame.shape[0]) != self._size:
            raise CameraError(f"camera '{self.name}': frame size changed from {self._size} to {frame.shape[1::-1]}")
        return frame

    def close(self) -> None:
        """Stop the reader and release the capture; a reader still inside a read (a V4L2 device waits up to 10 s)
        releases it itself when that read returns, never this thread under it."""
        with self._arrived:
            self._stop.set()
        if self._reader is not None:
            self._reader.join(self.timeout_s + 1.0)
            with self._arrived:
                if self._reading:
                    self._abandoned = True
                    return
        self._cap.release()


def _is_device(path: str) -> bool:
    """A character device (a V4L2 camera node)."""
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return path.startswith("/dev/")


def _bgr(frame: np.ndarray) -> np.ndarray:
    return frame if frame.ndim == 3 else np.repeat(frame[:, :, None], 3, axis=2)
