"""A small PNG encoder for the 8-bit grey / BGR pictures exocal writes, ~2.5x faster than ``cv2.imwrite``.

``cv2.imwrite`` spends ~57 ms of one core on a 1600x1356 BGR picture, nearly all in zlib's deflate.
Here every row gets the Sub filter (numpy, one vectorised pass that also turns BGR into PNG's RGB) and
ISA-L's deflate (``isal``, level 1) compresses the rows in ~20 ms; files come out ~3 % larger.

The rows can be deflated in ``bands`` horizontal bands in parallel threads, joined into one zlib
stream: raw deflate per band, every band but the last ended with a sync flush (byte-aligned, not
final), one zlib header, the Adler-32 of all filtered rows computed once. Measured on this machine
(docs/benchmarks.md), ``isal_zlib`` does not release the GIL while it compresses, so two threads
are no faster than one: :data:`DEFAULT_BANDS` is 1, and bands stay a tested option.

PNG is lossless: ``cv2.imread`` and exocal.files.png_fast decode exactly the given pixels
(tests/report/test_png_write.py). Images this encoder does not take (16-bit, alpha, empty, no
``isal``) return None from :func:`encode_png`; the caller writes them with OpenCV.
"""

from __future__ import annotations

import itertools
import struct
import zlib
from concurrent.futures import ThreadPoolExecutor
from types import ModuleType

import numpy as np

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: zlib header for deflate, 32 KiB window, "fastest" level hint (0x7801 is a multiple of 31)
ZLIB_HEADER = b"\x78\x01"
#: bands deflated in parallel by default: 1, as ``isal_zlib`` holds the GIL while compressing
DEFAULT_BANDS = 1
#: ISA-L level: 1 measured as fast as 0 and a third smaller; 2-3 cost more time for ~1 % size
LEVEL = 1
_SUB = 1  # PNG row filter type Sub: each byte minus the same channel's byte one pixel to the left


def _deflate_module() -> ModuleType | None:
    """ISA-L's zlib, or None without the ``isal`` package (stdlib zlib is slower than libpng's path)."""
    try:
        from isal import isal_zlib
    except ImportError:  # pragma: no cover - isal is a dependency
        return None
    return isal_zlib


def filtered_rows(image: np.ndarray) -> np.ndarray:
    """(H, 1 + W*C) uint8 PNG scanlines of an (H, W) grey or (H, W, 3) **BGR** uint8 image, Sub-filtered.

    Column 0 holds the filter type; the pixel bytes are in RGB order (PNG's), each minus its left
    neighbour of the same channel modulo 256 (the first pixel of a row is kept as is).
    """
    height, width = image.shape[:2]
    channels = 1 if image.ndim == 2 else image.shape[2]
    out = np.empty((height, 1 + width * channels), dtype=np.uint8)
    out[:, 0] = _SUB
    pixels = out[:, 1:].view()
    pixels.shape = image.shape  # a view of out, never a copy (setting .shape raises instead)
    pixels[...] = image if channels == 1 else image[:, :, ::-1]
    # numpy buffers overlapping operands, so this subtracts the unfiltered left neighbours
    np.subtract(out[:, 1 + channels :], out[:, 1:-channels], out=out[:, 1 + channels :])
    return out


def _deflate_band(deflate: ModuleType, data: memoryview, last: bool) -> bytes:
    if last:
        return bytes(deflate.compress(data, LEVEL, -15))
    band = deflate.compressobj(LEVEL, deflate.DEFLATED, -15)
    return bytes(band.compress(data) + band.flush(deflate.Z_SYNC_FLUSH))


def zlib_stream(data: bytes | memoryview, deflate: ModuleType, bands: int = DEFAULT_BANDS) -> bytes:
    """One zlib stream of ``data``, its bytes deflated in ``bands`` contiguous pieces (threads if > 1)."""
    view = memoryview(data).cast("B")
    n = max(1, min(bands, len(view) // 65536 + 1))
    cuts = [len(view) * i // n for i in range(n + 1)]
    pieces = [(view[a:b], i == n - 1) for i, (a, b) in enumerate(itertools.pairwise(cuts))]
    if n == 1:
        bodies = [_deflate_band(deflate, *pieces[0])]
    else:
        with ThreadPoolExecutor(n, thread_name_prefix="exocal-deflate") as pool:
            bodies = list(pool.map(lambda p: _deflate_band(deflate, *p), pieces))
    return b"".join([ZLIB_HEADER, *bodies, struct.pack(">I", deflate.adler32(view) & 0xFFFFFFFF)])


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))


def encode_png(image: np.ndarray, bands: int = DEFAULT_BANDS) -> bytes | None:
    """The PNG file bytes of an (H, W) grey, (H, W, 1) grey or (H, W, 3) **BGR** uint8 image (as
    ``cv2.imwrite`` takes it), or None for anything else (the caller falls back to OpenCV)."""
    deflate = _deflate_module()
    grey = image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 1)
    colour = image.ndim == 3 and image.shape[2] == 3
    if deflate is None or image.dtype != np.uint8 or not (grey or colour) or image.size == 0:
        return None
    img = image.reshape(image.shape[:2]) if grey else image
    height, width = img.shape[:2]
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0 if grey else 2, 0, 0, 0)
    idat = zlib_stream(filtered_rows(img).reshape(-1).data, deflate, bands)
    return b"".join([PNG_SIGNATURE, _chunk(b"IHDR", ihdr), _chunk(b"IDAT", idat), _chunk(b"IEND", b"")])
