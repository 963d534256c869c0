"""A fast path for the PNGs OpenCV writes: 8-bit grey or RGB, not interlaced, rows filtered None/Sub/Up.

Reading a 1600x1200 frame with ``cv2.imread`` spends almost all of its ~40 ms in zlib's inflate.
ISA-L's inflate (the ``isal`` package) does the same in a third of the time; the three row filters
OpenCV's writer uses (it writes every row with the Sub filter) are undone with numpy. PNG is
lossless, so the pixels are exactly those ``cv2.imread`` returns (tests/files/test_png_fast.py).

Anything else (16-bit, palette, alpha, interlace, Average / Paeth rows, a bad CRC, a truncated
stream, no ``isal``) returns None: the caller reads the file with OpenCV, which keeps its errors.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np

from exocal.files.png_inflate import CHANNELS, PNG_SIGNATURE, Inflated, inflate_module, inflate_png
from exocal.files.png_inflate import parse as _parse

__all__ = ["CHANNELS", "FAST_FILTERS", "PNG_SIGNATURE", "Inflated", "_parse", "pixels", "read_png"]

#: row filter types undone here (0 None, 1 Sub, 2 Up); 3 Average and 4 Paeth go to OpenCV
FAST_FILTERS = (0, 1, 2)


def _inflate_module() -> ModuleType | None:
    return inflate_module()


def read_png(path: Path | str) -> np.ndarray | None:
    """(H, W) grey or (H, W, 3) **RGB** uint8 pixels of a simple PNG, or None when it is not one.

    None also for any file this reader does not fully trust (see the module doc); never raises on a
    file's content (OSError of reading the file aside).
    """
    inflate = _inflate_module()
    if inflate is None:
        return None
    inflated = inflate_png(path, inflate)
    return None if inflated is None else pixels(inflated)


def pixels(inflated: Inflated) -> np.ndarray | None:
    """The pixels of :func:`exocal.files.png_inflate.inflate_png`'s rows (as :func:`read_png`), or None
    for row filters the fast path leaves to OpenCV."""
    width, height, channels, raw = inflated
    stride = width * channels
    rows = np.frombuffer(raw, dtype=np.uint8).reshape(height, stride + 1)
    out = _unfilter(rows[:, 0], rows[:, 1:], channels)
    if out is None:
        return None
    return out.reshape(height, width) if channels == 1 else out.reshape(height, width, channels)


def _unfilter(filters: np.ndarray, rows: np.ndarray, channels: int) -> np.ndarray | None:
    """Undo the per-row filters of (H,) ``filters`` on (H, W*C) filtered bytes; None for Average / Paeth."""
    if not np.isin(filters, FAST_FILTERS).all():
        return None
    height, stride = rows.shape
    shape = (-1, stride // channels, channels)
    sub = filters == 1
    if sub.all():  # what OpenCV writes: one running sum (mod 256) along each row, per channel
        return np.cumsum(rows.reshape(shape), axis=1, dtype=np.uint8).reshape(height, stride)
    out = np.array(rows, dtype=np.uint8)  # a writable copy; None rows are final
    if sub.any():  # each Sub row: a running sum along the row, per channel
        out[sub] = np.cumsum(out[sub].reshape(shape), axis=1, dtype=np.uint8).reshape(-1, stride)
    for r in np.flatnonzero(filters == 2):  # Up rows add the (final) row above, in order
        if r > 0:
            out[r] += out[r - 1]
    return out
