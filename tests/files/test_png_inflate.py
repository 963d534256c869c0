"""The numpy-free half of the PNG fast path (exocal.files.png_inflate): png_fast's pixels come from it."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from exocal.files import png_fast
from exocal.files.png_inflate import inflate_module, inflate_png, parse

isal_zlib = pytest.importorskip("isal.isal_zlib")


@pytest.mark.parametrize("channels", [1, 3])
def test_inflated_rows_give_read_pngs_pixels(tmp_path: Path, channels: int) -> None:
    shape = (30, 41, 3) if channels == 3 else (30, 41)
    img = np.random.default_rng(5).integers(0, 256, shape, dtype=np.uint8)
    path = tmp_path / "f.png"
    cv2.imwrite(str(path), img)
    inflated = inflate_png(path, isal_zlib)
    assert inflated is not None
    w, h, c, raw = inflated
    assert (w, h, c, len(raw)) == (41, 30, channels, 30 * (41 * channels + 1))
    pixels = png_fast.pixels(inflated)
    assert pixels is not None and np.array_equal(pixels, png_fast.read_png(path))
    assert inflate_module() is not None


def test_what_is_not_a_simple_png_is_not_inflated(tmp_path: Path) -> None:
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\nnot a png")
    assert inflate_png(bad, isal_zlib) is None
    with pytest.raises(OSError):
        inflate_png(tmp_path / "missing.png", isal_zlib)


def test_isal_crc_parses_like_zlibs_and_refuses_the_same_corrupt_chunk(tmp_path: Path) -> None:
    """inflate_png checks the chunks with ISA-L's CRC-32: the same checksum as zlib's."""
    path = tmp_path / "f.png"
    cv2.imwrite(str(path), np.random.default_rng(3).integers(0, 256, (64, 80, 3), dtype=np.uint8))
    data = path.read_bytes()
    assert parse(data, isal_zlib.crc32) == parse(data) is not None
    idat = data.index(b"IDAT")
    corrupt = data[: idat + 10] + bytes([data[idat + 10] ^ 1]) + data[idat + 11 :]  # one bit of the stream
    assert parse(corrupt) is None and parse(corrupt, isal_zlib.crc32) is None
