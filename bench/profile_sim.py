"""CPU profile of one ``exocal solve --sim`` (issue 17): where the command's own CPU goes.

``cProfile`` with a CPU timer (``time.process_time``: all threads of this process, not the detection
workers) around the command's ``main()``, summed into the steps of ``solve --sim``. The sim capture's
writer thread (noise + PNG, when the tree has one) and its noise thread (the draws, when the tree has
one) are timed on their own with ``time.thread_time``: their CPU is also counted under whatever the
main thread was doing meanwhile (mostly the renders).

    MUJOCO_GL=egl PYTHONPATH=<tree> python bench/profile_sim.py [--out DIR] [--save PROF]
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import functools
import io
import os
import pstats
import sys
import tempfile
import time
from typing import Any

#: (label, file name part, function name): cumulative CPU of that function; "" file = built-in, own time
ROWS = [
    ("simulate_capture (render, noise, PNG of 20 frames)", "solve_sim.py", "simulate_capture"),
    ("  mjr_render", "", "<built-in method mujoco._render.mjr_render>"),
    ("  mjr_readPixels", "", "<built-in method mujoco._render.mjr_readPixels>"),
    ("  mujoco.Renderer() init", "renderer.py", "__init__"),
    ("  RobotScene() build", "scene.py", "__init__"),
    ("  add_sensor_noise on the main thread", "noise.py", "add_sensor_noise"),
    ("  PNG writes on the main thread (frames + pictures)", "json_io.py", "atomic_write_with"),
    ("detect_capture (waiting for the pool)", "capture_detect.py", "detect_capture"),
    ("solve_chain", "pipeline.py", "solve_chain"),
    ("_write_pictures", "solve_run.py", "_write_pictures"),
    ("  write_overlay (MuJoCo overlay picture)", "overlay.py", "write_overlay"),
]


def _timed_writer(writer_cpu: list[float]) -> None:
    """Time the sim capture's per-frame writer job (on its own thread) when this tree has one."""
    import exocal.sim.capture as capture

    job = getattr(capture, "_write_frame", None)
    if job is None:
        return

    @functools.wraps(job)
    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.thread_time()
        try:
            return job(*args, **kwargs)
        finally:
            writer_cpu[0] += time.thread_time() - t0

    capture._write_frame = timed  # type: ignore[attr-defined]
    import exocal.sim.noise as noise

    draw = getattr(noise, "sensor_noise", None)
    if draw is None or not hasattr(noise, "NoiseDraws"):  # a tree whose writer draws the noise itself
        return

    @functools.wraps(draw)
    def timed_draw(*args: Any, **kwargs: Any) -> Any:
        t0 = time.thread_time()
        try:
            return draw(*args, **kwargs)
        finally:
            writer_cpu[1] += time.thread_time() - t0

    noise.sensor_noise = timed_draw  # type: ignore[attr-defined]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=None, help="output folder of the solve (default: a temp folder)")
    ap.add_argument("--save", default=None, help="also save the raw profile here")
    args = ap.parse_args()
    from exocal.cli.app import main as exocal_main

    writer_cpu = [0.0, 0.0]  # the writer thread's CPU, the noise thread's (trees that have one)
    _timed_writer(writer_cpu)
    with tempfile.TemporaryDirectory(prefix="exocal-profile-sim-") as tmp:
        sys.argv = ["exocal", "solve", "--sim", "--out", args.out or os.path.join(tmp, "out")]
        prof = cProfile.Profile(time.process_time)
        load0, c0, w0 = os.getloadavg()[0], time.process_time(), time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
            prof.runcall(exocal_main)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    if args.save:
        prof.dump_stats(args.save)
    stats: dict[Any, Any] = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    import exocal

    print(f"tree {os.path.dirname(os.path.dirname(exocal.__file__))}: load average {load0:.1f} -> "
          f"{os.getloadavg()[0]:.1f}, wall {wall:.2f} s, process CPU {cpu:.2f} s, "
          f"sim capture writer thread CPU {writer_cpu[0]:.2f} s, noise thread CPU {writer_cpu[1]:.2f} s\n")  # fmt: skip
    print("| part | CPU [s] | share |")
    print("|---|---|---|")
    for label, file_part, fn in ROWS:
        if file_part:
            v = sum(s[3] for (f, _, name), s in stats.items() if name == fn and f.endswith(file_part))
        else:
            v = sum(s[2] for (_, _, name), s in stats.items() if name == fn)
        print(f"| {label} | {v:.2f} | {100 * v / cpu:.0f} % |")


if __name__ == "__main__":
    main()
