"""A fast path for the PNGs OpenCV writes: 8-bit grey or RGB, not interlaced, rows filtered None/Sub/Up.

Reading a 1600x1200 frame with ``cv2.imread`` spends almost all of its ~40 ms in zlib's inflate.
ISA-L's inflate (the ``isal`` package) does the same in a third of the time; the three row filters
OpenCV's writer uses (it writes every row with the Sub filter) are undone with numpy. PNG is
lossless, so the pixels are exactly those ``cv2.imread`` returns (tests/files/test_png_fast.py).

Anything else (16-bit, palette, alpha, interlace, Average / Paeth rows, a bad CRC, a truncated
stream, no ``isal``) returns None: the caller reads the file with OpenCV, which keeps its errors.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from types import ModuleType

import numpy as np

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG colour types of the fast path and their channels: 0 grey, 2 RGB
CHANNELS = {0: 1, 2: 3}
#: row filter types undone here (0 None, 1 Sub, 2 Up); 3 Average and 4 Paeth go to OpenCV
FAST_FILTERS = (0, 1, 2)


def _inflate_module() -> ModuleType | None:
    try:
        from isal import isal_zlib
    except ImportError:  # without ISA-L the fast path has nothing over OpenCV's libpng
        return None
    return isal_zlib


def read_png(path: Path | str) -> np.ndarray | None:
    """(H, W) grey or (H, W, 3) **RGB** uint8 pixels of a simple PNG, or None when it is not one.

    None also for any file this reader does not fully trust (see the module doc); never raises on a
    file's content (OSError of reading the file aside).
    """
    inflate = _inflate_module()
    if inflate is None:
        return None
    data = Path(path).read_bytes()
    parsed = _parse(data)
    if parsed is None:
        return None
    width, height, channels, idat = parsed
    stride = width * channels
    try:
        raw = inflate.decompress(idat)
    except Exception:  # a corrupt stream: OpenCV reports it
        return None
    if len(raw) != height * (stride + 1):
        return None
    rows = np.frombuffer(raw, dtype=np.uint8).reshape(height, stride + 1)
    pixels = _unfilter(rows[:, 0], rows[:, 1:], channels)
    if pixels is None:
        return None
    return pixels.reshape(height, width) if channels == 1 else pixels.reshape(height, width, channels)


def _parse(data: bytes) -> tuple[int, int, int, bytes] | None:
    """(width, height, channels, concatenated IDAT) of a PNG the fast path decodes, else None."""
    if not data.startswith(PNG_SIGNATURE):
        return None
    pos, idat, header = len(PNG_SIGNATURE), [], None
    view = memoryview(data)
    while pos + 12 <= len(data):
        (length,) = struct.unpack_from(">I", data, pos)
        kind = data[pos + 4 : pos + 8]
        end = pos + 8 + length
        if end + 4 > len(data):
            return None  # truncated
        body = view[pos + 8 : end]
        (crc,) = struct.unpack_from(">I", data, end)
        if kind in (b"IHDR", b"IDAT") and zlib.crc32(body, zlib.crc32(kind)) != crc:  # libpng checks them too
            return None
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body) if length == 13 else None
        elif kind == b"IDAT":
            idat.append(body)
        elif kind in (b"PLTE", b"tRNS", b"IEND"):
            if kind == b"IEND":
                break
            return None  # a palette or transparency: OpenCV's conversion applies
        pos = end + 4
    else:
        return None  # no IEND: truncated
    if header is None or not idat:
        return None
    width, height, bit_depth, color_type, compression, filter_method, interlace = header
    if bit_depth != 8 or color_type not in CHANNELS or compression or filter_method or interlace:
        return None
    if width == 0 or height == 0:
        return None
    return width, height, CHANNELS[color_type], b"".join(idat)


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
