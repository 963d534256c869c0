"""png_fast: the pixels of OpenCV's PNGs exactly as cv2.imread gives them; everything else falls back."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from exocal.errors import InputFileError
from exocal.files import png_fast
from exocal.files.capture_folder import IMREAD_FLAGS, read_gray, read_image

pytest.importorskip("isal")


def _image(rng: np.random.Generator, h: int, w: int, channels: int) -> np.ndarray:
    """Smooth shapes plus noise: every filter byte and wrap-around of the running sums occurs."""
    y, x = np.mgrid[0:h, 0:w]
    base = (127 + 100 * np.sin(x / 7.0) * np.cos(y / 5.0)).astype(np.int64)
    img = np.clip(base[..., None] + rng.integers(-40, 40, (h, w, channels)), 0, 255).astype(np.uint8)
    return img[..., 0] if channels == 1 else img


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))


def _png(pixels: np.ndarray, filters: list[int], bit_depth: int = 8) -> bytes:
    """A PNG written here with the given row filters (0 None, 1 Sub, 2 Up, 4 Paeth as raw bytes)."""
    h, w = pixels.shape[:2]
    c = 1 if pixels.ndim == 2 else pixels.shape[2]
    rows = pixels.reshape(h, w * c).astype(np.int64)
    raw = bytearray()
    for r in range(h):
        f = filters[r % len(filters)]
        cur = rows[r]
        if f == 1:
            left = np.concatenate([np.zeros(c, np.int64), cur[:-c]])
            cur = cur - left
        elif f == 2:
            cur = cur - (rows[r - 1] if r else 0)
        raw.append(f)
        raw += (cur % 256).astype(np.uint8).tobytes()  # filter 4 rows stay unfiltered bytes: only the tag matters
    ihdr = struct.pack(">IIBBBBB", w, h, bit_depth, 0 if c == 1 else 2, 0, 0, 0)
    return (
        png_fast.PNG_SIGNATURE
        + _chunk(b"IHDR", ihdr)
        + _chunk(b"tEXt", b"Software\x00test")
        + _chunk(b"IDAT", zlib.compress(bytes(raw))[:100])
        + _chunk(b"IDAT", zlib.compress(bytes(raw))[100:])
        + _chunk(b"IEND", b"")
    )


@pytest.mark.parametrize("channels", [1, 3])
def test_opencv_written_pngs_read_exactly_as_opencv_reads_them(tmp_path: Path, channels: int) -> None:
    img = _image(np.random.default_rng(channels), 61, 83, channels)
    path = tmp_path / "f.png"
    cv2.imwrite(str(path), img)
    fast = png_fast.read_png(path)
    assert fast is not None  # the fast path took it
    want = cv2.imread(str(path), IMREAD_FLAGS)
    assert np.array_equal(read_image(path, (83, 61)), want)
    assert np.array_equal(read_gray(path, (83, 61)), cv2.cvtColor(want, cv2.COLOR_BGR2GRAY))


def test_mixed_none_sub_up_rows_decode_exactly(tmp_path: Path) -> None:
    img = _image(np.random.default_rng(4), 40, 37, 3)
    path = tmp_path / "mixed.png"
    path.write_bytes(_png(img, [0, 1, 2, 2, 1, 0, 2]))
    fast = png_fast.read_png(path)
    assert fast is not None and np.array_equal(fast, img)  # RGB order, as written
    assert np.array_equal(read_image(path, (37, 40)), cv2.imread(str(path), IMREAD_FLAGS))
    assert np.array_equal(read_image(path, (37, 40)), img[..., ::-1])


def test_what_the_fast_path_does_not_take_goes_to_opencv(tmp_path: Path) -> None:
    img = _image(np.random.default_rng(5), 30, 20, 3)
    paeth = tmp_path / "paeth.png"
    paeth.write_bytes(_png(img, [1, 4]))  # Paeth rows
    assert png_fast.read_png(paeth) is None
    assert np.array_equal(read_image(paeth, (20, 30)), cv2.imread(str(paeth), IMREAD_FLAGS))
    deep = tmp_path / "deep.png"
    cv2.imwrite(str(deep), (img.astype(np.uint16) * 257))
    assert png_fast.read_png(deep) is None
    assert np.array_equal(read_image(deep, (20, 30)), cv2.imread(str(deep), IMREAD_FLAGS))
    rgba = tmp_path / "rgba.png"
    cv2.imwrite(str(rgba), np.dstack([img, img[..., :1]]))
    assert png_fast.read_png(rgba) is None
    want = cv2.cvtColor(cv2.imread(str(rgba), IMREAD_FLAGS), cv2.COLOR_BGR2GRAY)
    assert np.array_equal(read_gray(rgba, (20, 30)), want)


def test_damaged_files_are_refused_with_opencvs_error(tmp_path: Path) -> None:
    img = _image(np.random.default_rng(6), 30, 20, 3)
    good = tmp_path / "good.png"
    cv2.imwrite(str(good), img)
    data = bytearray(good.read_bytes())
    bad_crc = tmp_path / "crc.png"
    at = data.index(b"IDAT") + 10
    bad_crc.write_bytes(bytes(data[:at]) + bytes([data[at] ^ 0xFF]) + bytes(data[at + 1 :]))
    assert png_fast.read_png(bad_crc) is None
    truncated = tmp_path / "cut.png"
    truncated.write_bytes(bytes(data[: len(data) // 2]))
    assert png_fast.read_png(truncated) is None
    with pytest.raises(InputFileError, match="cannot read image"):
        read_image(truncated, (20, 30))
    with pytest.raises(InputFileError, match="cannot read image"):
        read_gray(tmp_path / "missing.png", (20, 30))
    with pytest.raises(InputFileError, match="image is 20x30"):
        read_gray(good, (30, 20))


def test_without_isal_every_png_goes_to_opencv(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "f.png"
    img = _image(np.random.default_rng(7), 10, 12, 3)
    cv2.imwrite(str(path), img)
    monkeypatch.setattr(png_fast, "_inflate_module", lambda: None)
    assert png_fast.read_png(path) is None
    assert np.array_equal(read_image(path, (12, 10)), img)
