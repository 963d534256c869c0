"""Checks that catch bad calibrations: degenerate motion, mismatched images, wrong print scale."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exocal.geometry import rotations, se3
from exocal.geometry.se3 import Array

MIN_ROTATION_SPREAD_DEG = 30.0
MIN_AXIS_RATIO = 0.05


@dataclass(frozen=True)
class MotionReport:
    max_rotation_deg: float  # largest relative rotation between two poses
    axis_ratio: float  # smallest / largest eigenvalue of the rotation-axis scatter (0 = all parallel)
    weakest_axis_world: Array  # (3,) unit direction with the least rotation about it

    def warnings(self) -> list[str]:
        out = []
        if self.max_rotation_deg < MIN_ROTATION_SPREAD_DEG:
            out.append(
                f"degenerate motion: the hand rotates only {self.max_rotation_deg:.1f} deg between poses "
                f"(want >= {MIN_ROTATION_SPREAD_DEG:.0f} deg); add poses with larger wrist rotations"
            )
        if self.axis_ratio < MIN_AXIS_RATIO:
            out.append(
                f"degenerate motion: rotation axes are nearly parallel (ratio {self.axis_ratio:.3f}); "
                f"add poses that rotate the hand about {axis_name(self.weakest_axis_world)}"
            )
        return out


def axis_name(direction: Array) -> str:
    d = np.asarray(direction, dtype=np.float64)
    k = int(np.argmax(np.abs(d)))
    return f"the world {'xyz'[k]} axis (direction [{d[0]:+.2f}, {d[1]:+.2f}, {d[2]:+.2f}])"


def motion_report(T_hand_in_world: Sequence[Array]) -> MotionReport:
    """Rotation diversity of the robot poses (hand orientation in the world).

    The largest relative rotation over all pairs, and the scatter of rotation
    axes of every pose relative to the mean orientation (world frame).
    """
    R = np.stack([np.asarray(T)[:3, :3] for T in T_hand_in_world])
    cos = (np.einsum("aji,bji->ab", R, R) - 1.0) / 2.0  # trace(R_a^T R_b)
    max_deg = float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)).max()))
    R_mean = se3.mean_rotation(R)
    rv = rotations.matrix_to_rotvec(R @ R_mean.T)  # (N, 3) axes in the world frame
    w, V = np.linalg.eigh(rv.T @ rv)
    ratio = float(w[0] / w[-1]) if w[-1] > 0 else 0.0
    return MotionReport(max_deg, ratio, V[:, 0])


def outlier_threshold_px(frame_rms_px: Array) -> float:
    """Frames above this chain RMS are outliers: far above the typical frame."""
    r = np.asarray(frame_rms_px, dtype=np.float64)
    med = float(np.median(r))
    mad = float(np.median(np.abs(r - med))) * 1.4826
    return max(1.0, 4.0 * med, med + 6.0 * mad)


def consecutive_runs(indices: Sequence[int]) -> list[tuple[int, int]]:
    """[(first, last)] runs of consecutive integers."""
    runs: list[tuple[int, int]] = []
    for i in sorted(indices):
        if runs and i == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], i)
        else:
            runs.append((i, i))
    return runs


def board_scale_warning(
    scale: float, sigma: float | None, marker_length_m: float, feature: str = "a marker"
) -> str | None:
    """The board looks printed at the wrong scale (> 3 sigma and > 0.3 % off); ``feature`` of length
    ``marker_length_m`` is what to measure (a ChArUco board: "a black square" and its square length)."""
    if sigma is None or not np.isfinite(sigma):
        return None
    off = abs(scale - 1.0)
    if off > 3.0 * sigma and off > 0.003:
        return (
            f"the board looks printed at {scale * 100:.2f} % (+/- {sigma * 100:.2f} %): measure {feature} with "
            f"calipers; expected {marker_length_m * 1000:.2f} mm (solved with the estimated scale)"
        )
    return None
