"""The numpy-free half of :mod:`exocal.files.png_fast`: a simple PNG's file read, checked and inflated.

:func:`inflate_png` gives the filtered rows as bytes (ISA-L's inflate, which runs outside the GIL);
:func:`exocal.files.png_fast.pixels` undoes the row filters with numpy. Split so that
:mod:`exocal.files.frame_prefetch` can inflate frames before numpy is imported. Standard library and
``isal`` only.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG colour types of the fast path and their channels: 0 grey, 2 RGB
CHANNELS = {0: 1, 2: 3}

#: (width, height, channels, the inflated rows: height * (1 filter byte + width * channels) bytes)
Inflated = tuple[int, int, int, bytes]


def inflate_module() -> ModuleType | None:
    """ISA-L's zlib, or None without the ``isal`` package (the fast path has nothing over libpng then)."""
    try:
        from isal import isal_zlib
    except ImportError:
        return None
    return isal_zlib


def inflate_png(path: Path | str, inflate: ModuleType) -> Inflated | None:
    """The checked, inflated rows of a simple PNG, or None when it is not one (see png_fast's module doc);
    never raises on a file's content (OSError of reading the file aside)."""
    parsed = parse(Path(path).read_bytes(), getattr(inflate, "crc32", zlib.crc32))
    if parsed is None:
        return None
    width, height, channels, idat = parsed
    try:
        raw = inflate.decompress(idat)
    except Exception:  # a corrupt stream: OpenCV reports it
        return None
    if len(raw) != height * (width * channels + 1):
        return None
    return width, height, channels, raw


def parse(data: bytes, crc32: Callable[..., int] = zlib.crc32) -> tuple[int, int, int, bytes] | None:
    """(width, height, channels, concatenated IDAT) of a PNG the fast path decodes, else None.

    ``crc32(data, start)``: zlib's by default; ISA-L's (the same checksum, ~6x faster) when reading with it.
    """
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
        if kind in (b"IHDR", b"IDAT") and crc32(body, zlib.crc32(kind)) != crc:  # libpng checks them too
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
