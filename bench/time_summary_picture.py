"""Time of calibrate_output.png alone: `PYTHONPATH=<tree> python bench/time_summary_picture.py new|old` (old = a tree with the matplotlib summary_figure)."""

import sys
import time

t0 = time.perf_counter()
from pathlib import Path

import numpy as np

from exocal.geometry import se3

img = np.full((1080, 1920, 3), 90, np.uint8)
names = [f"frames/{i:03d}.png" for i in range(20)]
rms = list(np.linspace(0.02, 0.08, 20))
used = [True] * 20
T = se3.make_T(se3.rpy_to_R([2.0, 0.1, 0.3]), [1.3, 0.7, 0.83])
bw = [se3.make_T(np.eye(3), [0.5, 0.1 * i / 20, 0.4]) for i in range(20)]
t1 = time.perf_counter()
if sys.argv[1] == "old":
    from exocal.report import pictures

    pictures.summary_figure(
        Path("/tmp/pv_old.png"), img, names, rms, used, np.random.default_rng(0).normal(0, 0.05, (2000, 2)), T, bw, "t"
    )
else:
    from exocal.report import pictures
    from exocal.report.summary import summary_image
    from exocal.report.verdict import solve_verdict

    s = summary_image(img, names, rms, used, None, T, np.array([b[:3, 3] for b in bw]), T, "T", ["x"])
    pictures.write_png(Path("/tmp/pv_new.png"), s, solve_verdict(0.05, 20, 0))
t2 = time.perf_counter()
print(sys.argv[1], f"imports+setup {t1 - t0:.2f} s, summary picture (import+draw+write) {t2 - t1:.2f} s")
