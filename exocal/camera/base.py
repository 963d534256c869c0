"""The Camera Protocol every backend implements (opencv, realsense, folder, sim)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from exocal.schema import CameraIntrinsics


class Camera(Protocol):
    """A source of BGR frames."""

    name: str

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) [px]."""
        ...

    def intrinsics_hint(self) -> CameraIntrinsics | None:
        """Device intrinsics when the backend knows them (realsense, sim), else None."""
        ...

    def grab(self) -> np.ndarray:
        """A fresh BGR uint8 (H, W, 3) frame taken after this call (stale buffered frames flushed)."""
        ...

    def close(self) -> None: ...
