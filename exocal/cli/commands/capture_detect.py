"""Detecting the board in a capture folder's frames, with a progress bar (`exocal solve` and `exocal verify`)."""

from __future__ import annotations

import contextlib
import functools

from exocal.cli.ui import progress
from exocal.files.capture_folder import Capture, read_image
from exocal.vision.batch import detect_sources
from exocal.vision.detect import BoardObservation


def detect_capture(cap: Capture, corner_refine: str = "edge", workers: int = 0) -> list[BoardObservation | None]:
    """The board's observation in each frame of ``cap`` (None where not found); refuses a board seen in none.

    ``workers``: detection processes (0: one per core, 1: this process only); each reads its own frames.
    """
    n = len(cap.image_paths)
    size = (int(cap.manifest.camera.image_size[0]), int(cap.manifest.camera.image_size[1]))
    load = functools.partial(read_image, expected_size=size)
    with contextlib.closing(progress(range(n), "detecting board", total=n)) as bar:  # closed on errors too
        return detect_sources(
            cap.image_paths,
            load,
            cap.board,
            corner_refine,
            where=str(cap.folder),
            workers=workers,
            on_frame=lambda _i: next(bar, None),
        ).observations
