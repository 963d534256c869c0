"""bench.bench_png: the encode and GIL rows run and report every encoder (numbers are not checked)."""

from __future__ import annotations

import numpy as np

from bench import bench_png


def test_encode_and_gil_rows_run_on_a_small_picture() -> None:
    image = np.random.default_rng(0).integers(0, 256, (30, 41, 3), dtype=np.uint8)
    lines = bench_png.encode_rows(image, repeats=2)
    assert [line.split(" wall")[0].strip() for line in lines] == [
        "cv2.imencode",
        "png_write bands=1",
        "png_write bands=2",
    ]
    assert all(int(line.rsplit("size ", 1)[1]) > 0 for line in lines)
    gil = bench_png.gil_rows(image.tobytes(), calls=1)
    assert len(gil) == 3 and all("two threads" in line for line in gil)
