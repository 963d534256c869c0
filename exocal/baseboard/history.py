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

#: A frame whose single-frame PnP leaves an RMS above this fraction of its marker size [px / px] is not
#: this board: its ids were seen, but not in its layout (another board sharing the ids, e.g. the hand board
#: even-larger-4x4 read as coarse-3x3-arm2: 1800-2400 px RMS). A decoded marker's corners lie within about
#: one bit cell of the truth (1/8 of a 6x6 marker with its border), else its bits would not decode; sim and
#: synthetic views of the right board fit to 0.04-0.5 px on 20-55 px markers (< 0.03 of a marker).
MAX_LAYOUT_RMS_FRACTION = 0.25
#: Marker size [px] assumed when an observation does not carry one (the smallest that decodes reliably).
FALLBACK_MARKER_PX = 20.0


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
    (4 each; a ChArUco board's chessboard corners count one each) were seen, or when the corners do not
    fit the board's layout (:func:`fits_layout`).

    With the frame's (H, W) ``gray`` image a patch around the board is kept for mean-image pooling.
    """
    if obs.n_corners < 4 * min_markers:
        return None
    keys = obs.point_keys
    try:
        res = solve_pnp(obs.object_points_m, obs.image_points_px, K, dist, covariance=False)
    except SolveError:
        return None
    if not fits_layout(res, obs.marker_px):
        return None
    patch = crop_patch(gray, obs.image_points_px, obs.board) if gray is not None else None
    return FrameEstimate(label, keys, obs.object_points_m, obs.image_points_px, res, obs.marker_px, patch)


def fits_layout(res: PnPResult, marker_px: float | None) -> bool:
    """Whether a single-frame PnP fits the board: RMS <= :data:`MAX_LAYOUT_RMS_FRACTION` of a marker."""
    size = FALLBACK_MARKER_PX if marker_px is None or not np.isfinite(marker_px) else float(marker_px)
    return bool(np.isfinite(res.rms_px) and res.rms_px <= MAX_LAYOUT_RMS_FRACTION * size)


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
