"""exocal.report.png_write: lossless PNGs (decoded by OpenCV and by exocal's reader), bands joined."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from exocal.files.png_fast import read_png
from exocal.report import png_write
from exocal.report.pictures import _imwrite, write_png
from exocal.report.verdict import Verdict, with_banner

SHAPES = [(1, 1), (1, 7), (5, 1), (2, 3), (17, 31), (64, 129), (301, 257)]


def _image(rng: np.random.Generator, shape: tuple[int, int], channels: int, smooth: bool) -> np.ndarray:
    full = shape if channels == 0 else (*shape, channels)
    if smooth:  # a gradient with a little noise: long matches, like real pictures
        base = np.add.outer(np.arange(shape[0]), np.arange(shape[1])) % 256
        noise = rng.integers(0, 3, full)
        return ((base if channels == 0 else base[:, :, None]) + noise).astype(np.uint8)
    return rng.integers(0, 256, full, dtype=np.uint8)


def _decode_both(data: bytes, tmp_path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    path = tmp_path / "x.png"
    path.write_bytes(data)
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED), read_png(path)


@pytest.mark.parametrize("channels", [0, 1, 3])
@pytest.mark.parametrize("bands", [1, 2, 3])
@pytest.mark.parametrize("smooth", [False, True])
def test_pixels_survive_cv2_and_png_fast(tmp_path: Path, channels: int, bands: int, smooth: bool) -> None:
    rng = np.random.default_rng(17 + channels + 10 * bands)
    for shape in SHAPES:
        image = _image(rng, shape, channels, smooth)
        data = png_write.encode_png(image, bands=bands)
        assert data is not None
        by_cv2, by_fast = _decode_both(data, tmp_path)
        want = image.reshape(shape) if channels in (0, 1) else image
        np.testing.assert_array_equal(by_cv2, want)  # OpenCV decodes to BGR, as given
        assert by_fast is not None
        np.testing.assert_array_equal(by_fast, want if channels != 3 else want[:, :, ::-1])  # RGB


def test_large_image_in_many_bands_is_one_zlib_stream() -> None:
    rng = np.random.default_rng(3)
    data = rng.integers(0, 8, 1_000_003, dtype=np.uint8).tobytes()
    deflate = png_write._deflate_module()
    assert deflate is not None
    stream = png_write.zlib_stream(data, deflate, bands=4)
    assert zlib.decompress(stream) == data  # header, joined bands and Adler-32 all checked by zlib
    one = png_write.zlib_stream(data, deflate, bands=1)
    assert zlib.decompress(one) == data


def test_chunks_have_correct_crcs_and_ihdr() -> None:
    image = np.random.default_rng(5).integers(0, 256, (9, 13, 3), dtype=np.uint8)
    data = png_write.encode_png(image, bands=2)
    assert data is not None and data.startswith(png_write.PNG_SIGNATURE)
    pos, kinds = len(png_write.PNG_SIGNATURE), []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
        assert crc == zlib.crc32(kind + body)
        if kind == b"IHDR":
            assert struct.unpack(">IIBBBBB", body) == (13, 9, 8, 2, 0, 0, 0)
        kinds.append(kind)
        pos += 12 + length
    assert kinds == [b"IHDR", b"IDAT", b"IEND"]


def test_filtered_rows_are_sub_filtered_rgb() -> None:
    image = np.array([[[1, 2, 3], [5, 7, 250]]], dtype=np.uint8)  # one row, two BGR pixels
    rows = png_write.filtered_rows(image)
    # filter 1, then R G B of pixel 0, then (250-3, 7-2, 5-1) mod 256
    assert rows.tolist() == [[1, 3, 2, 1, 247, 5, 4]]


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((4, 4), dtype=np.uint16),
        np.zeros((4, 4, 4), dtype=np.uint8),
        np.zeros((4, 4, 2), dtype=np.uint8),
        np.zeros((0, 4, 3), dtype=np.uint8),
        np.zeros((4, 4, 3), dtype=np.float32),
    ],
)
def test_images_it_does_not_take_return_none(image: np.ndarray) -> None:
    assert png_write.encode_png(image) is None


def test_write_png_writes_the_banner_picture_losslessly(tmp_path: Path) -> None:
    image = np.random.default_rng(11).integers(0, 256, (41, 63, 3), dtype=np.uint8)
    verdict = Verdict("PASS", ("RMS 0.3 px",))
    path = tmp_path / "pic.png"
    assert write_png(path, image, verdict) is verdict
    np.testing.assert_array_equal(cv2.imread(str(path), cv2.IMREAD_UNCHANGED), with_banner(image, verdict))
    assert [p.name for p in tmp_path.iterdir()] == ["pic.png"]  # no temp file left


@pytest.mark.parametrize(
    "image", [np.arange(48, dtype=np.uint16).reshape(4, 4, 3) * 1000, np.full((4, 5, 4), 7, np.uint8)]
)
def test_imwrite_falls_back_to_cv2_for_16_bit_and_alpha(tmp_path: Path, image: np.ndarray) -> None:
    path = tmp_path / "pic.png"
    _imwrite(path, image)
    back = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert back.dtype == image.dtype
    np.testing.assert_array_equal(back, image)
