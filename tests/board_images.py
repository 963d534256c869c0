"""Synthetic camera images of flat boards (no rendering): boards warped into an 800x600 view."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from exocal import boards
from exocal.geometry import se3
from exocal.schema import BoardSpec, CameraIntrinsics

#: Small synthetic camera: 800x600, boards ~0.4 m away, markers ~55 px.
SIZE = (800, 600)
K = np.array([[780.0, 0.0, 401.5], [0.0, 781.0, 297.0], [0.0, 0.0, 1.0]])
QUIET_PX = 30


def synthetic_image(
    views: Sequence[tuple[BoardSpec, np.ndarray]], rng: np.random.Generator, noise_dn: float = 2.0
) -> np.ndarray:
    """(H, W, 3) BGR: each board (with a white quiet zone) warped to ``T_board_in_cam`` on a grey background."""
    img = np.full((SIZE[1], SIZE[0]), 90.0)
    for spec, T in views:
        px_per_m = 2.0 * 55 / spec.marker_length_m  # supersampled texture
        tex = cv2.copyMakeBorder(boards.board_image(spec, px_per_m), QUIET_PX, QUIET_PX, QUIET_PX, QUIET_PX,
                                 cv2.BORDER_CONSTANT, value=255)  # fmt: skip
        w, h = boards.extent_m(spec)
        # texture pixel (u, v) centre -> board point (x, y, 0); the marker area starts at u = QUIET_PX - 0.5
        A = np.array([[1 / px_per_m, 0, -w / 2 - (QUIET_PX - 0.5) / px_per_m],
                      [0, -1 / px_per_m, h / 2 + (QUIET_PX - 0.5) / px_per_m], [0, 0, 1]])  # fmt: skip
        H = K @ np.column_stack([T[:3, 0], T[:3, 1], T[:3, 3]]) @ A
        warped = cv2.warpPerspective(tex.astype(np.float32), H, SIZE, flags=cv2.INTER_AREA, borderValue=-1)
        img = np.where(warped >= 0, warped, img)
    img = img + rng.normal(0.0, noise_dn, img.shape)
    gray = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)


def board_pose(x_m: float, tilt_rad: float = 0.5) -> np.ndarray:
    """A board facing the camera at lateral offset ``x_m``, ~0.42 m away, tilted about its x."""
    return se3.make_T(se3.rpy_to_R([np.pi - tilt_rad, 0.0, 0.1]), [x_m, 0.02, 0.42])


def write_intrinsics(path: Path, size: tuple[int, int] = SIZE) -> Path:
    path.write_text(CameraIntrinsics(K=K.tolist(), dist=[0.0] * 5, image_size=size).model_dump_json())
    return path


def grid_spec(n: int, marker_m: float, name: str = "big") -> BoardSpec:
    """An n x n DICT_6X6_250 grid board, ids 0..n*n-1, gaps a tenth of the marker length."""
    return BoardSpec(
        name=name,
        dictionary="DICT_6X6_250",
        markers_x=n,
        markers_y=n,
        marker_length_m=marker_m,
        marker_separation_m=marker_m / 10,
        ids=list(range(n * n)),
    )
