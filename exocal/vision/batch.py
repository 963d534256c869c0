"""Detection of one board over the frames of a capture (images in, observations out)."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import numpy as np

from exocal.errors import DetectionError
from exocal.schema import BoardSpec
from exocal.vision.detect import BoardObservation, Detection, describe_miss, detect_board


@dataclasses.dataclass(frozen=True)
class FrameDetections:
    """Per-frame observations of the board (None where it was not found) and the first raw detection."""

    observations: list[BoardObservation | None]
    first: Detection | None  # for diagnostics (what a frame showed when the board was missed)


def detect_frames(
    images: Iterable[np.ndarray], board: BoardSpec, corner_refine: str = "edge", where: str = "<frames>"
) -> FrameDetections:
    """Detect ``board`` in each (H, W[, 3]) image; a :class:`DetectionError` when it is in none of them.

    ``images`` may be a lazy iterable (one frame in memory at a time); ``where`` names the frames in errors.
    """
    obs: list[BoardObservation | None] = []
    first: Detection | None = None
    for img in images:
        o, det = detect_board(img, board, corner_refine)
        first = first or det
        obs.append(o if o.n_corners else None)
    if all(o is None for o in obs) and first is not None:
        raise DetectionError(f"{where}: in all {len(obs)} frames: " + describe_miss(first, board))
    return FrameDetections(obs, first)


def with_corner_noise(
    observations: Sequence[BoardObservation | None], noise_px: float, rng: np.random.Generator
) -> list[BoardObservation | None]:
    """The observations with Gaussian noise of ``noise_px`` [px, 1 sigma] added to every corner (frame order)."""
    if noise_px <= 0:
        return list(observations)
    return [
        None
        if o is None
        else dataclasses.replace(
            o, image_points_px=o.image_points_px + rng.normal(0, noise_px, o.image_points_px.shape)
        )
        for o in observations
    ]
