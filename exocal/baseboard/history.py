"""Single-frame board estimates of a static scene and the bounded history they are pooled from."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from exocal.baseboard.mean_image import Patch, crop_patch
from exocal.errors import SolveError
from exocal.geometry.se3 import Array
from exocal.vision.detect import BoardObservation
from exocal.vision.pnp import PnPResult, solve_pnp


@dataclass(frozen=True)
class FrameEstimate:
    """One frame's board observation and its single-frame PnP."""

    label: str
    corner_keys: np.ndarray  # (N,) int: marker_id * 4 + corner index (ArUco order)
    object_points_m: Array  # (N, 3) [m] board frame
    image_points_px: Array  # (N, 2) [px]
    pnp: PnPResult
    marker_px: float | None
    patch: Patch | None = None  # grey crop around the board (mean-image pooling), when kept

    @property
    def rms_px(self) -> float:
        return self.pnp.rms_px

    @property
    def T_board_in_cam(self) -> Array:
        return self.pnp.T_board_in_cam


def estimate_frame(
    label: str,
    obs: BoardObservation,
    K: ArrayLike,
    dist: ArrayLike,
    min_markers: int = 2,
    gray: np.ndarray | None = None,
) -> FrameEstimate | None:
    """Single-frame PnP of an observation; None when fewer than ``min_markers`` markers' worth of corners
    (4 each; a ChArUco board's chessboard corners count one each) were seen.

    With the frame's (H, W) ``gray`` image a patch around the board is kept for mean-image pooling.
    """
    if obs.n_corners < 4 * min_markers:
        return None
    keys = obs.point_keys
    try:
        res = solve_pnp(obs.object_points_m, obs.image_points_px, K, dist, covariance=False)
    except SolveError:
        return None
    patch = crop_patch(gray, obs.image_points_px, obs.board) if gray is not None else None
    return FrameEstimate(label, keys, obs.object_points_m, obs.image_points_px, res, obs.marker_px, patch)


class PoseHistory:
    """The latest ``max_size`` frame estimates (older ones drop out)."""

    def __init__(self, max_size: int = 30) -> None:
        if max_size < 1:
            raise SolveError(f"history size must be >= 1, got {max_size}")
        self.max_size = max_size
        self._frames: deque[FrameEstimate] = deque(maxlen=max_size)

    def add(self, frame: FrameEstimate) -> None:
        self._frames.append(frame)

    def clear(self) -> None:
        self._frames.clear()

    def __len__(self) -> int:
        return len(self._frames)

    @property
    def frames(self) -> list[FrameEstimate]:
        return list(self._frames)

    def top_k(self, k: int) -> list[FrameEstimate]:
        """The ``k`` lowest-residual frames (stable order for ties)."""
        if k < 1:
            raise SolveError(f"top-k must be >= 1, got {k}")
        return sorted(self._frames, key=lambda f: f.rms_px)[:k]
