"""OpenCV's own log (C++, straight to stderr, past any exocal message) held down while a call runs."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import cv2


@contextlib.contextmanager
def opencv_log_below(level: str = "error") -> Iterator[None]:
    """OpenCV logs at most ``"error"`` messages (or nothing: ``"silent"``) inside the block; its level restored
    after. Not for threads that draw at the same time: the level is the process's."""
    logging = cv2.utils.logging
    before = logging.getLogLevel()
    target = logging.LOG_LEVEL_SILENT if level == "silent" else logging.LOG_LEVEL_ERROR
    logging.setLogLevel(min(before, target))  # never louder than it was (OPENCV_LOG_LEVEL=SILENT, a nested block)
    try:
        yield
    finally:
        logging.setLogLevel(before)
