"""Detecting the board in a capture folder's frames, with a progress bar (`exocal solve` and `exocal verify`)."""

from __future__ import annotations

import contextlib

from exocal.cli.ui import progress
from exocal.files.capture_folder import Capture, iter_images
from exocal.vision.batch import detect_frames
from exocal.vision.detect import BoardObservation


def detect_capture(cap: Capture, corner_refine: str = "edge") -> list[BoardObservation | None]:
    """The board's observation in each frame of ``cap`` (None where not found); refuses a board seen in none."""
    n = len(cap.image_paths)
    with contextlib.closing(progress(iter_images(cap), "detecting board", total=n)) as images:  # closed on errors too
        return detect_frames(images, cap.board, corner_refine, where=str(cap.folder)).observations
