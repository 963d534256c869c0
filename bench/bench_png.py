"""PNG encode alone: cv2.imencode vs exocal.report.png_write (1 and 2 bands), and whether the deflate
libraries release the GIL (two threads vs one).

``PYTHONPATH=<tree> python -m bench.bench_png PICTURE.png [...]`` (e.g. a solve's aruco_reproject_check.png);
medians of ``--repeats`` runs, wall (perf_counter) and CPU (process_time) of this process.
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time
import zlib
from collections.abc import Callable

import cv2
import numpy as np

from exocal.report import png_write


def _median_ms(fn: Callable[[], object], repeats: int) -> tuple[float, float, object]:
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return statistics.median(walls) * 1e3, statistics.median(cpus) * 1e3, out


def encode_rows(image: np.ndarray, repeats: int) -> list[str]:
    """One line per encoder: median wall / CPU [ms] and the file size [bytes]."""
    runs: dict[str, Callable[[], bytes | None]] = {
        "cv2.imencode": lambda: cv2.imencode(".png", image)[1].tobytes(),
        "png_write bands=1": lambda: png_write.encode_png(image, 1),
        "png_write bands=2": lambda: png_write.encode_png(image, 2),
    }
    lines = []
    for label, fn in runs.items():
        wall, cpu, out = _median_ms(fn, repeats)
        size = len(out) if isinstance(out, bytes) else 0
        lines.append(f"{label:18s} wall {wall:6.1f} ms  cpu {cpu:6.1f} ms  size {size}")
    return lines


def _repeat(fn: Callable[[], object], calls: int) -> None:
    for _ in range(calls):
        fn()


def gil_rows(data: bytes, calls: int = 4) -> list[str]:
    """Speed-up of two threads over one thread for ``calls`` compressions of half of ``data`` each."""
    from isal import isal_zlib

    half = data[: len(data) // 2]
    fns: dict[str, Callable[[], object]] = {
        "isal_zlib.compress level 1": lambda: isal_zlib.compress(half, 1, -15),
        "isal_zlib.compressobj level 1": lambda: isal_zlib.compressobj(1, isal_zlib.DEFLATED, -15).compress(half),
        "zlib.compress level 1 (control)": lambda: zlib.compress(half, 1),
    }
    lines = []
    for label, fn in fns.items():
        t = time.perf_counter()
        for _ in range(2 * calls):
            fn()
        serial = time.perf_counter() - t
        threads = [threading.Thread(target=_repeat, args=(fn, calls)) for _ in range(2)]
        t = time.perf_counter()
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        both = time.perf_counter() - t
        lines.append(
            f"{label:32s} one thread {serial * 1e3:6.0f} ms  two threads {both * 1e3:6.0f} ms  x{serial / both:.2f}"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("pictures", nargs="+")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    for path in args.pictures:
        image = cv2.imread(path)
        print(f"{path} {image.shape}")
        for line in encode_rows(image, args.repeats):
            print("  " + line)
    print("GIL (filtered rows of the first picture):")
    for line in gil_rows(png_write.filtered_rows(cv2.imread(args.pictures[0])).tobytes()):
        print("  " + line)


if __name__ == "__main__":
    main()
