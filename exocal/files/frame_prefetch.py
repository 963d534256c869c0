"""Frames decoded ahead on a background thread, while a command still imports its modules.

`exocal solve` spends its first ~0.35 s on one core importing typer, pydantic, numpy, the schema and
OpenCV before detection can start; the frame reader needs none of them except numpy and OpenCV. A
:class:`Prefetch` started at that point decodes frames on the idle core into grey pixels, with
:func:`fast_gray` -- the very function :func:`exocal.files.capture_folder.read_gray` calls -- so a
frame taken from it (:func:`take`) holds the same pixels the reader would have decoded itself.

Every frame is decoded once: the prefetcher claims a frame before it decodes it, a reader claims the
frames it reaches first (the prefetcher then skips them) and waits for one being decoded. A frame the
fast path cannot decode (not a simple PNG, unreadable) is left to the reader, which raises its own
error. The prefetcher stops after ``max_bytes`` of pixels not yet taken, so memory stays bounded.

This module imports only the standard library (numpy and OpenCV are imported on the thread).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

#: pixels [bytes] decoded ahead and not yet taken at most (~35 grey 1600x1200 frames)
MAX_BYTES = 64 * 2**20


def fast_gray(path: Path | str) -> Any:
    """(H, W) uint8 grey pixels of a simple PNG (:mod:`exocal.files.png_fast`, converted with OpenCV's
    RGB->grey), or None when the fast path does not read the file (the caller reads it with OpenCV)."""
    if Path(path).suffix.lower() != ".png":
        return None
    import cv2

    from exocal.files import png_fast

    try:
        img = png_fast.read_png(path)
    except OSError:  # missing or unreadable: OpenCV's path reports it
        return None
    if img is None:
        return None
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)


class _Slot:
    def __init__(self) -> None:
        self.done = threading.Event()
        self.pixels: Any = None


class Prefetch:
    """Decodes ``paths`` in order on a daemon thread (started by the constructor unless ``start`` is False:
    then :meth:`run` is the thread's loop, to call directly)."""

    def __init__(self, paths: Sequence[Path | str], max_bytes: int = MAX_BYTES, start: bool = True) -> None:
        self._keys = [_key(p) for p in paths]
        self._paths = list(paths)
        self._max_bytes = max_bytes
        self._lock = threading.Lock()
        self._slots: dict[str, _Slot] = {}
        self._claimed: set[str] = set()  # every frame claimed by the prefetcher or a reader
        self._held = 0  # bytes decoded and not taken
        self._closed = False
        self.thread = threading.Thread(target=self.run, name="exocal-prefetch", daemon=True)
        if start:
            self.thread.start()

    def run(self) -> None:
        for key, path in zip(self._keys, self._paths, strict=True):
            with self._lock:
                if self._closed or self._held > self._max_bytes:
                    return
                if key in self._claimed:
                    continue
                self._claimed.add(key)
                slot = self._slots[key] = _Slot()
            try:
                slot.pixels = fast_gray(path)
            except BaseException:  # the reader decodes it again and raises its own error
                slot.pixels = None
            finally:
                with self._lock:
                    self._held += 0 if slot.pixels is None else slot.pixels.nbytes
                slot.done.set()

    def close(self) -> None:
        """Decode no further frame (the one being decoded is finished) and drop those not taken."""
        with self._lock:
            self._closed = True
            self._slots.clear()

    def take(self, path: Path | str) -> Any:
        """The frame's grey pixels if the prefetcher decoded (or is decoding) it, else None; a frame is
        handed out once (the caller then owns it)."""
        key = _key(path)
        with self._lock:
            slot = self._slots.pop(key, None)
            if slot is None:
                self._claimed.add(key)  # the prefetcher must not decode it now
                return None
        slot.done.wait()
        with self._lock:
            self._held -= 0 if slot.pixels is None else slot.pixels.nbytes
        return slot.pixels


_active: Prefetch | None = None


def start(paths: Sequence[Path | str], max_bytes: int = MAX_BYTES) -> Prefetch:
    """Start decoding ``paths`` ahead for :func:`take` (a running prefetch is stopped first)."""
    global _active
    stop()
    _active = Prefetch(paths, max_bytes)
    return _active


def stop() -> None:
    """Forget the prefetched frames (the thread finishes its current frame)."""
    global _active
    if _active is not None:
        _active.close()
    _active = None


def take(path: Path | str) -> Any:
    """The prefetched grey pixels of ``path`` (see :meth:`Prefetch.take`), or None: decode it yourself."""
    active = _active
    return None if active is None else active.take(path)


def _key(path: Path | str) -> str:
    return os.path.abspath(os.fspath(path))
