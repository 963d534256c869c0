"""vision.remap: chunked, cropped bilinear sampling equals one ``cv2.remap`` of the whole float frame."""

from __future__ import annotations

import cv2
import numpy as np

from exocal.vision import remap


def test_remap_rows_matches_one_remap() -> None:
    img = np.random.default_rng(0).uniform(0, 255, (60, 80)).astype(np.float32)
    mx = np.random.default_rng(1).uniform(0, 79, (40000, 3)).astype(np.float32)
    my = np.random.default_rng(2).uniform(0, 59, (40000, 3)).astype(np.float32)
    out = remap.remap_rows(img, mx, my)
    np.testing.assert_array_equal(out[:100], cv2.remap(img, mx[:100], my[:100], cv2.INTER_LINEAR))
    np.testing.assert_array_equal(out[-100:], cv2.remap(img, mx[-100:], my[-100:], cv2.INTER_LINEAR))


def test_remap_rows_crop_is_bit_identical_to_the_whole_frame() -> None:
    """remap_rows converts only the box its samples reach: the same values as remapping the whole float
    frame, also for samples near, on and beyond the frame's edges and for NaN samples."""
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (90, 120), dtype=np.uint8)
    whole = img.astype(np.float32)
    for lo, hi in [((30, 20), (70, 50)), ((-3, -2), (5, 4)), ((110, 80), (125, 95)), ((-9, -9), (-2.5, -2.5))]:
        mx = rng.uniform(lo[0], hi[0], (500, 7)).astype(np.float32)
        my = rng.uniform(lo[1], hi[1], (500, 7)).astype(np.float32)
        np.testing.assert_array_equal(remap.remap_rows(img, mx, my), cv2.remap(whole, mx, my, cv2.INTER_LINEAR))
    mx[0, 0] = np.nan
    np.testing.assert_array_equal(remap.remap_rows(img, mx, my)[1:], cv2.remap(whole, mx, my, cv2.INTER_LINEAR)[1:])
