"""Synthetic base-board observations (projected corners, no rendering) for the pooling tests."""

from __future__ import annotations

import numpy as np

from exocal import boards
from exocal.baseboard.pooled import estimate_frame
from exocal.geometry import se3
from exocal.vision.detect import BoardObservation
from exocal.vision.pnp import project

K = np.array([[1400.0, 0.0, 955.0], [0.0, 1402.0, 545.0], [0.0, 0.0, 1.0]])
DIST = np.zeros(5)
SPEC = boards.load_board("coarse-3x3-arm1")
#: Board ~1.2 m from the camera, tilted ~35 deg (like a base board seen by a scene camera).
T_BOARD_IN_CAM = se3.make_T(se3.rpy_to_R([np.pi - 0.6, 0.05, 0.2]), [0.05, -0.02, 1.2])


def observation(
    noise_px: np.ndarray | float, rng: np.random.Generator, ids: list[int] | None = None
) -> BoardObservation:
    """The board's corners projected through K, plus ``noise_px`` (a (N, 2) offset or a sigma)."""
    ids_arr = np.asarray(ids if ids is not None else SPEC.ids)
    obj = boards.geometry(SPEC).object_points(ids_arr)
    img = project(obj, T_BOARD_IN_CAM, K, DIST)
    img = img + (noise_px if isinstance(noise_px, np.ndarray) else rng.normal(0.0, noise_px, img.shape))
    return BoardObservation(SPEC, ids_arr, obj, img, marker_px=30.0)


def frames(n: int, rng: np.random.Generator, sigma: float = 0.1, static: np.ndarray | None = None) -> list:
    out = []
    for i in range(n):
        noise = rng.normal(0.0, sigma, (36, 2)) + (0.0 if static is None else static)
        out.append(estimate_frame(f"f{i}", observation(noise, rng), K, DIST))
    return out
