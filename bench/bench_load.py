"""Load of `exocal solve`: wall time and peak RSS for captures of 20, 100 and 500 frames at 1280x720.

Images: the clean 1280x720 renders cached by :mod:`bench.bench_sigma_frames` (run it, or its
``--render-only``, first); a capture of more frames than are rendered reuses them in order, frame k
showing render ``k mod n_rendered`` with that render's own robot pose (so every image matches its pose;
repeated views only). The frames are symbolic links into the cache. Each solve runs in its own process
(``exocal solve CAPTURE --out OUT``); its peak RSS comes from ``os.wait4``.

Run: ``MUJOCO_GL=egl python -m bench.bench_load [--sizes 20 100 500]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from exocal.schema import CameraInfo, CaptureManifest, FrameRecord, RobotInfo
from exocal.schema import json_io as io


def make_capture(folder: Path, cache: Path, n: int) -> None:
    """A capture folder of ``n`` frames over the cached renders (symlinks) and their poses."""
    from bench.bench_sigma_frames import render_cache

    frames_dir = cache / "frames"
    n_rendered = len(list(frames_dir.glob("[0-9][0-9][0-9][0-9].png")))
    if n_rendered == 0:
        raise SystemExit(f"no renders in {frames_dir}: run `python -m bench.bench_sigma_frames --render-only` first")
    q, truth = render_cache(cache, n_rendered)
    (folder / "frames").mkdir(parents=True)
    records = []
    for k in range(n):
        j = k % n_rendered
        rel = f"frames/{k:04d}.png"
        os.symlink(frames_dir / f"{j:04d}.png", folder / rel)
        records.append(
            FrameRecord(
                image=rel,
                T_hand_in_world=truth["T_hand_in_world"][j].tolist(),
                joint_positions=q[j].tolist(),
                stamp=f"2026-01-01T00:{k // 60 % 60:02d}:{k % 60:02d}Z",
            )
        )
    manifest = CaptureManifest(
        format="exocal.capture/1",
        mode="eye_to_hand",
        board="even-larger-4x4",
        camera=CameraInfo(name="scene", image_size=(1280, 720), K=None, dist=None),
        robot=RobotInfo(model="panda", joint_names=[f"panda_joint{i}" for i in range(1, 8)]),
        frames=records,
    )
    io.save_model(manifest, folder / "capture.json")


def run_solve(capture: Path, out: Path) -> tuple[float, float, int]:
    """(wall time [s], peak RSS [MB], exit code) of one `exocal solve` in its own process."""
    t0 = time.perf_counter()
    p = subprocess.Popen(
        [sys.executable, "-c", "from exocal.cli.app import main; main()", "solve", str(capture), "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    return wall, usage.ru_maxrss / 1024.0, p.returncode


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/exocal_bench_sigma"))
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 100, 500])
    args = ap.parse_args()
    print("\n## load of `exocal solve`, 1280x720 frames (clean sim renders, reused beyond those rendered)")
    print("| frames | wall time [s] | s per frame | peak RSS [MB] | exit |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            cap = Path(tmp) / f"cap{n}"
            make_capture(cap, args.cache, n)
            wall, rss, code = run_solve(cap, Path(tmp) / f"out{n}")
            print(f"| {n} | {wall:.1f} | {wall / n:.3f} | {rss:.0f} | {code} |", flush=True)


if __name__ == "__main__":
    main()
