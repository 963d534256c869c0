"""Time of calibrate_output.png alone (import + draw + write).

``PYTHONPATH=<tree> python bench/time_summary_picture.py new|old`` (old: a tree that still has the
matplotlib ``summary_figure``, e.g. main before h-preview).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path


def main(which: str) -> None:
    t0 = time.perf_counter()
    import numpy as np

    from exocal.geometry import se3

    img = np.full((1080, 1920, 3), 90, np.uint8)
    names = [f"frames/{i:03d}.png" for i in range(20)]
    rms = list(np.linspace(0.02, 0.08, 20))
    used = [True] * 20
    T = se3.make_T(se3.rpy_to_R([2.0, 0.1, 0.3]), [1.3, 0.7, 0.83])
    boards_world = [se3.make_T(np.eye(3), [0.5, 0.1 * i / 20, 0.4]) for i in range(20)]
    t1 = time.perf_counter()
    from exocal.report import pictures

    if which == "old":
        res = np.random.default_rng(0).normal(0, 0.05, (2000, 2))
        pictures.summary_figure(Path("/tmp/summary_old.png"), img, names, rms, used, res, T, boards_world, "t")  # type: ignore[attr-defined]
    else:
        from exocal.report.summary import summary_image
        from exocal.report.verdict import solve_verdict

        xyz = np.array([b[:3, 3] for b in boards_world])
        pic = summary_image(img, names, rms, used, None, T, xyz, T, "T_cam_in_world", ["20 poses"])
        pictures.write_png(Path("/tmp/summary_new.png"), pic, solve_verdict(0.05, 20, 0))
    t2 = time.perf_counter()
    print(f"{which}: setup {t1 - t0:.2f} s, summary picture (import + draw + write) {t2 - t1:.2f} s")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "new")
