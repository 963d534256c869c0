"""Detecting the board in a capture folder's frames, with a progress bar (`exocal solve` and `exocal verify`)."""

from __future__ import annotations

import contextlib
import functools

from exocal.cli.ui import progress
from exocal.files.capture_folder import Capture, read_gray
from exocal.vision.batch import PendingDetections, start_detection
from exocal.vision.detect import BoardObservation


def detect_capture(cap: Capture, corner_refine: str = "edge", workers: int = 0) -> list[BoardObservation | None]:
    """The board's observation in each frame of ``cap`` (None where not found); refuses a board seen in none.

    ``workers``: detection processes (0: one per core, 1: this process only); each reads its own frames.
    """
    with start_capture_detection(cap, corner_refine, workers) as pending:
        return collect_capture_detection(pending, len(cap.image_paths))


def start_capture_detection(cap: Capture, corner_refine: str = "edge", workers: int = 0) -> PendingDetections:
    """:func:`detect_capture` begun in the background (the pool's workers detect while the caller goes on);
    finish it with :func:`collect_capture_detection`, inside ``with`` so the pool always shuts down."""
    size = (int(cap.manifest.camera.image_size[0]), int(cap.manifest.camera.image_size[1]))
    load = functools.partial(
        read_gray, expected_size=size, size_source=cap.size_source
    )  # detection needs grey pixels only
    return start_detection(cap.image_paths, load, cap.board, corner_refine, where=str(cap.folder), workers=workers)


def collect_capture_detection(pending: PendingDetections, n: int) -> list[BoardObservation | None]:
    """The observations of :func:`start_capture_detection`, in frame order, with a progress bar."""
    with contextlib.closing(progress(range(n), "detecting board", total=n)) as bar:  # closed on errors too
        return pending.collect(on_frame=lambda _i: next(bar, None)).observations
