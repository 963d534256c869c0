"""The camera side of the live preview: grab, process, publish; bounded by frames or seconds."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from exocal.cli.preview_server import PreviewState
from exocal.errors import SourceEndedError
from exocal.preview.live import PreviewFrame, PreviewProcessor


@dataclass(frozen=True)
class LoopResult:
    frames: int
    seconds: float
    last: PreviewFrame | None


def run_loop(
    grab: Callable[[], np.ndarray],
    processor: PreviewProcessor,
    state: PreviewState,
    intrinsics_known: bool,
    max_frames: int | None = None,
    max_seconds: float | None = None,
    min_period_s: float = 0.0,
    clock: Callable[[], float] = time.monotonic,
    on_frame: Callable[[PreviewFrame], None] | None = None,
) -> LoopResult:
    """Grab and publish frames until ``max_frames`` / ``max_seconds`` (None: until interrupted) or the end of a
    finite source (a video file, a folder: each frame once)."""
    t0 = clock()
    last = None
    n = 0
    while (max_frames is None or n < max_frames) and (max_seconds is None or clock() - t0 < max_seconds):
        t_frame = clock()
        try:
            image = grab()
        except SourceEndedError:
            break
        last = publish_frame(image, processor, state, intrinsics_known)
        n += 1
        if on_frame is not None:
            on_frame(last)
        wait = min_period_s - (clock() - t_frame)
        if wait > 0:
            time.sleep(wait)
    return LoopResult(n, clock() - t0, last)


def publish_frame(
    image_bgr: np.ndarray, processor: PreviewProcessor, state: PreviewState, intrinsics_known: bool
) -> PreviewFrame:
    frame = processor.process(image_bgr)
    state.publish(frame.annotated_bgr, frame.coverage_bgr, frame.as_dict(intrinsics_known))
    return frame


class PublishingCamera:
    """Wraps a camera: every frame ``capture`` grabs is also shown on the preview page."""

    def __init__(self, camera: Any, processor: PreviewProcessor, state: PreviewState, intrinsics_known: bool) -> None:
        self._camera = camera
        self._processor = processor
        self._state = state
        self._known = intrinsics_known
        self.name = camera.name

    def __getattr__(self, name: str) -> Any:  # image_size, intrinsics_hint, scene, ... of the wrapped camera
        return getattr(self._camera, name)

    def grab(self) -> np.ndarray:
        image: np.ndarray = self._camera.grab()
        publish_frame(image, self._processor, self._state, self._known)
        return image

    def close(self) -> None:
        self._camera.close()
