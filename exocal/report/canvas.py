"""Blank picture canvases of one colour.

``np.full(shape, (b, g, r))`` broadcasts a 3-byte value over every pixel one at a time (~3 ms for an
800x520 panel); :func:`filled` copies one prepared row into every row instead (~0.1 ms), the same bytes.
"""

from __future__ import annotations

import numpy as np


def filled(height: int, width: int, color_bgr: tuple[int, int, int]) -> np.ndarray:
    """(height, width, 3) uint8 image of ``color_bgr`` everywhere (``np.full``'s bytes)."""
    out = np.empty((height, width * 3), dtype=np.uint8)
    out[...] = np.tile(np.asarray(color_bgr, dtype=np.uint8), width)
    return out.reshape(height, width, 3)
