"""OpenCV's own log (C++, straight to stderr, past any exocal message) held down while a call runs."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import cv2


@contextlib.contextmanager
def opencv_log_below(level: str = "error") -> Iterator[None]:
    """OpenCV logs only ``"error"`` messages (or nothing: ``"silent"``) inside the block; its level restored after."""
    logging = cv2.utils.logging
    before = logging.getLogLevel()
    logging.setLogLevel(logging.LOG_LEVEL_SILENT if level == "silent" else logging.LOG_LEVEL_ERROR)
    try:
        yield
    finally:
        logging.setLogLevel(before)
