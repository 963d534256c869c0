"""What one live frame says about the board: markers found, their size, distance, residual, tilt."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exocal.errors import ExocalError
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec
from exocal.vision import detect, pnp

#: Fewest detected corners (one marker) a pose is estimated from.
MIN_CORNERS = 4


@dataclass(frozen=True)
class FrameStats:
    """Numbers of one frame; pose fields are None when the board was not found (or too few corners)."""

    image_size: tuple[int, int]  # (width, height) [px]
    n_markers: int
    marker_px: float | None  # median marker edge [px]
    distance_m: float | None  # board origin distance from the camera centre [m]
    residual_px: float | None  # PnP reprojection RMS [px]
    tilt_x_deg: float | None  # board normal tilt about the camera x axis [deg] (up/down)
    tilt_y_deg: float | None  # board normal tilt about the camera y axis [deg] (left/right)
    T_board_in_cam: Array | None  # (4, 4)
    image_points_px: Array  # (N, 2) [px] detected corners of the board
    marker_quads: bool = True  # the corners are marker quads (4 each); False: ChArUco chessboard corners

    @property
    def found(self) -> bool:
        return self.n_markers > 0

    @property
    def tilt_deg(self) -> float | None:
        """Angle between the board normal and the camera's viewing axis [deg]."""
        if self.T_board_in_cam is None:
            return None
        n = self.T_board_in_cam[:3, 2]
        return math.degrees(math.acos(min(1.0, abs(float(n[2])) / max(float(np.linalg.norm(n)), 1e-12))))

    def as_dict(self) -> dict[str, object]:
        """JSON-ready numbers (no arrays but the pose's xyz)."""
        t = None if self.T_board_in_cam is None else [round(float(v), 4) for v in self.T_board_in_cam[:3, 3]]

        def r(v: float | None, nd: int) -> float | None:
            return None if v is None else round(v, nd)

        return {
            "image_size": list(self.image_size),
            "n_markers": self.n_markers,
            "n_corners": len(self.image_points_px),
            "marker_px": r(self.marker_px, 1),
            "distance_m": r(self.distance_m, 3),
            "residual_px": r(self.residual_px, 3),
            "tilt_deg": r(self.tilt_deg, 1),
            "tilt_x_deg": r(self.tilt_x_deg, 1),
            "tilt_y_deg": r(self.tilt_y_deg, 1),
            "board_xyz_in_cam_m": t,
        }


def board_tilts_deg(T_board_in_cam: Array) -> tuple[float, float]:
    """(tilt about camera x, tilt about camera y) [deg] of the board normal; (0, 0) faces the camera squarely.

    The normal is taken pointing towards the camera (-z_cam), so a board flipped by the planar
    ambiguity gives the same numbers as the board itself.
    """
    n = np.asarray(T_board_in_cam, dtype=np.float64)[:3, 2]
    if n[2] > 0:
        n = -n
    return math.degrees(math.atan2(float(n[1]), float(-n[2]))), math.degrees(math.atan2(float(n[0]), float(-n[2])))


def frame_stats(
    image_bgr: np.ndarray,
    spec: BoardSpec,
    K: Array,  # (3, 3)
    dist: Array,  # (k,)
    corner_refine: str = "subpix",
) -> FrameStats:
    """Detect ``spec`` in the (H, W, 3) frame and, with >= 4 corners, its pose by PnP."""
    obs, _ = detect.detect_board(image_bgr, spec, corner_refine=corner_refine)
    return stats_from_observation(obs, (int(image_bgr.shape[1]), int(image_bgr.shape[0])), K, dist)


def stats_from_observation(
    obs: detect.BoardObservation, image_size: tuple[int, int], K: Array, dist: Array
) -> FrameStats:
    """The pose numbers of a board observation (pure: no detection)."""
    pts = np.asarray(obs.image_points_px, dtype=np.float64).reshape(-1, 2)
    n = obs.n_markers
    quads = obs.points_per_id == 4
    if len(pts) < MIN_CORNERS:
        return FrameStats(image_size, n, obs.marker_px, None, None, None, None, None, pts, quads)
    try:
        res = pnp.solve_pnp(obs.object_points_m, pts, K, dist, covariance=False)
    except ExocalError:
        return FrameStats(image_size, n, obs.marker_px, None, None, None, None, None, pts, quads)
    T = res.T_board_in_cam
    tx, ty = board_tilts_deg(T)
    distance_m = float(np.linalg.norm(T[:3, 3]))
    return FrameStats(image_size, n, obs.marker_px, distance_m, res.rms_px, tx, ty, T, pts, quads)


def guess_K(image_size: tuple[int, int]) -> Array:
    """(3, 3) stand-in intrinsics when none are known: focal = image width [px], centred principal point."""
    w, h = image_size
    return np.array([[float(w), 0.0, (w - 1) / 2.0], [0.0, float(w), (h - 1) / 2.0], [0.0, 0.0, 1.0]])
