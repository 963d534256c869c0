"""Bilinear sampling of an image at many points with ``cv2.remap``, past its map-size limit and converting
only the part of the image the samples reach (the edge-fit corner refinement's profiles,
:mod:`exocal.vision.corners`)."""

from __future__ import annotations

import cv2
import numpy as np

#: cv2.remap refuses maps with SHRT_MAX (32767) or more rows or columns: larger maps go in row chunks.
REMAP_MAX_ROWS = 16384


def remap_rows(img: np.ndarray, map_x: np.ndarray, map_y: np.ndarray) -> np.ndarray:
    """Bilinear ``cv2.remap`` of (R, C) float32 maps, as float32, in chunks of at most REMAP_MAX_ROWS rows
    (a 20x20 board's 400 markers x 4 edges x 24 samples are 38400 rows, more than OpenCV takes at once).

    ``img`` (H, W) of any type is converted to float32 only in the box the maps reach (the markers,
    not the frame): bit-identical to remapping the converted frame (OpenCV quantises map coordinates
    to 1/32 px, which a whole-pixel shift keeps; outside the frame both read 0).
    """
    x0, y0, x1, y1 = _reach(map_x, map_y, img.shape)
    if x1 <= x0 or y1 <= y0:
        return np.zeros(map_x.shape, dtype=np.float32)  # every sample outside the frame
    crop = np.asarray(img[y0:y1, x0:x1], dtype=np.float32)
    mx, my = map_x - np.float32(x0), map_y - np.float32(y0)  # exact: whole-pixel shifts of float32 values
    if len(mx) <= REMAP_MAX_ROWS:
        return np.asarray(cv2.remap(crop, mx, my, cv2.INTER_LINEAR))
    parts = [
        cv2.remap(crop, mx[i : i + REMAP_MAX_ROWS], my[i : i + REMAP_MAX_ROWS], cv2.INTER_LINEAR)
        for i in range(0, len(mx), REMAP_MAX_ROWS)
    ]
    return np.concatenate(parts, axis=0)


def _reach(map_x: np.ndarray, map_y: np.ndarray, shape: tuple[int, ...]) -> tuple[int, int, int, int]:
    """The pixel box (x0, y0, x1, y1), end exclusive, clipped to the frame, that bilinear samples at the
    finite map coordinates read (one pixel more on each side)."""
    h, w = shape[:2]
    if map_x.size == 0:
        return 0, 0, 0, 0
    lo_x, hi_x, lo_y, hi_y = float(map_x.min()), float(map_x.max()), float(map_y.min()), float(map_y.max())
    if not np.isfinite([lo_x, hi_x, lo_y, hi_y]).all():  # NaN / inf samples read nothing: bound the others
        fx, fy = map_x[np.isfinite(map_x)], map_y[np.isfinite(map_y)]
        if fx.size == 0 or fy.size == 0:
            return 0, 0, 0, 0
        lo_x, hi_x, lo_y, hi_y = float(fx.min()), float(fx.max()), float(fy.min()), float(fy.max())
    x0 = int(np.clip(np.floor(lo_x) - 1, 0, w))
    x1 = int(np.clip(np.ceil(hi_x) + 2, 0, w))
    y0 = int(np.clip(np.floor(lo_y) - 1, 0, h))
    y1 = int(np.clip(np.ceil(hi_y) + 2, 0, h))
    return x0, y0, x1, y1
