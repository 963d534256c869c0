"""Speed benchmark (issue 17): whole-process wall times, ratios against an OpenCV-only script.

Runs, each as its own process, interleaved (so a busy machine slows both sides alike), the median
of ``--repeats`` runs:

* ``exocal solve CAPTURE --out OUT`` on the 16 real 1600x1200 frames of
  ``../shared/realdata/industrial_calibration_charuco_abb`` (imported with ``exocal import``)
  vs ``python bench/opencv_reference.py CAPTURE OUT`` (read, detect, PnP, calibrateHandEye, JSON);
* ``exocal --help``; ``exocal solve --sim --out OUT`` (render, detect, solve, pictures);
* detection per core (one OpenCV thread, CPU time) at 1920x1080 on the 4x4 default board with the
  default corner refinement, at 2 DN and 8 DN image noise;
* ``exocal solve`` on synthetic captures of 100 and 500 frames (homography renders): wall time and
  peak RSS, to show linear time and flat memory.

exocal's byte code is compiled first (``compileall`` into the checkout's ``__pycache__``, which git ignores), as
``pip install`` does: with ``PYTHONDONTWRITEBYTECODE`` set (as in this team's shell) every run would otherwise compile
exocal's ~80 modules again (~0.2 s of CPU per run) while numpy, OpenCV and the reference script's other imports come
compiled from site-packages. ``--no-precompile`` measures without it.

Wall times on a shared machine are noisy: each row also gives the CPU time (user + sys of the
process and all its descendants: the bench makes itself a child subreaper, so the detection pool's
fork server and its workers are counted too) and the load average before and after.

    python -m bench.bench_speed [--repeats 3] [--sim-repeats 1] [--sizes 100,500] [--skip-sim] [--baseline DIR]
        [--only-detection] [--detection-noise 2,8] [--no-precompile]
    python -m bench.bench_speed --only-sim [--sim-repeats 3]    # just the `exocal solve --sim` row
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXOCAL = [sys.executable, "-c", "from exocal.cli.app import main; main()"]
REFERENCE = [sys.executable, str(ROOT / "bench" / "opencv_reference.py")]


@dataclass
class Run:
    wall_s: float
    cpu_s: float  # user + sys of the process (and its children: the detection pool)
    max_rss_mb: float  # peak resident set of the largest process
    code: int
    load1: float = 0.0  # the 1-minute load average as the run started


def _become_subreaper() -> bool:
    """Orphaned descendants (the detection pool's fork server, the resource tracker) are re-parented to this
    process instead of init, so their CPU time is counted when they are reaped (Linux only)."""
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0) == 0  # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):
        return False


SUBREAPER = _become_subreaper()


def _reap_descendants(timeout_s: float = 30.0) -> float:
    """Wait for every remaining child (orphans re-parented here); the largest peak RSS [MB] among them."""
    rss = 0.0
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            pid, _, usage = os.wait4(-1, os.WNOHANG)
        except ChildProcessError:
            break
        if pid == 0:
            time.sleep(0.01)
            continue
        rss = max(rss, usage.ru_maxrss / 1024.0)
    return rss


def run(cmd: list[str], env: dict[str, str] | None = None, cwd: Path | None = None) -> Run:
    """One whole process: wall time (until it exits), CPU time of it and all its descendants, peak RSS."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load1 = os.getloadavg()[0]
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=cwd)
    assert p.stderr is not None
    err = p.stderr.read()
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    code = os.waitstatus_to_exitcode(status)
    p.returncode = code
    if code not in (0, 1):  # 1: a solve whose verdict or gate failed still wrote everything
        raise RuntimeError(f"{' '.join(cmd)} exited {code}: {err.decode()[-2000:]}")
    rss = max(usage.ru_maxrss / 1024.0, _reap_descendants() if SUBREAPER else 0.0)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    # RUSAGE_CHILDREN sums every reaped descendant: with the subreaper also the pool's fork server and, through
    # it, its workers (without it, only the process and the children it waited for itself)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return Run(wall, cpu, rss, code, load1)


def load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.1f} {b:.1f} {c:.1f}"


def median(xs: list[float]) -> float:
    return statistics.median(xs)


def precompile(tree: Path) -> None:
    """Byte-compile ``tree/exocal`` into its ``__pycache__`` (what an installed package has; see the docstring)."""
    import compileall

    compileall.compile_dir(str(tree / "exocal"), quiet=1)


def import_capture(tmp: Path) -> Path | None:
    sys.path.insert(0, str(ROOT))
    from bench.realdata import ABB

    if not ABB.is_dir():
        print(f"skipped the real-capture rows: {ABB} not found")
        return None
    cap = tmp / "abb"
    subprocess.run(
        [*EXOCAL, "import", "industrial-calibration", str(ABB), "--out", str(cap)],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return cap


def side_by_side(rows: dict[str, list[str]], repeats: int, tmp: Path) -> dict[str, list[Run]]:
    """Each command ``repeats`` times, interleaved; ``{out}`` in a command is a fresh folder per run."""
    runs: dict[str, list[Run]] = {name: [] for name in rows}
    for r in range(repeats):
        for name, cmd in rows.items():
            out = tmp / f"out-{name.replace(' ', '_').replace('/', '_')}-{r}"
            env, cwd = None, None
            if cmd and cmd[0].startswith("PYTHONPATH="):  # a row of another checkout (--baseline)
                env = dict(os.environ, PYTHONPATH=cmd[0].removeprefix("PYTHONPATH="))
                # run in it too: `python -c` puts the working directory first on sys.path, so from this
                # checkout's root the baseline row would import this checkout's exocal
                cwd = Path(env["PYTHONPATH"])
                cmd = cmd[1:]
            runs[name].append(run([c.replace("{out}", str(out)) for c in cmd], env, cwd))
    return runs


def print_runs(runs: dict[str, list[Run]], ref: str | None = None) -> None:
    print(
        "| command | median wall [s] | runs [s] | median CPU [s] | peak RSS [MB] | load (1 min) at the runs "
        "| vs reference (wall) | vs reference (CPU) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    ref_wall = median([r.wall_s for r in runs[ref]]) if ref else None
    ref_cpu = median([r.cpu_s for r in runs[ref]]) if ref else None
    for name, rs in runs.items():
        w, c = median([r.wall_s for r in rs]), median([r.cpu_s for r in rs])
        ratio = f"{w / ref_wall:.2f}x" if ref_wall else ""
        cpu_ratio = f"{c / ref_cpu:.2f}x" if ref_cpu else ""
        print(
            f"| `{name}` | {w:.2f} | {', '.join(f'{r.wall_s:.2f}' for r in rs)} | "
            f"{c:.2f} | {max(r.max_rss_mb for r in rs):.0f} | {', '.join(f'{r.load1:.1f}' for r in rs)} | "
            f"{ratio} | {cpu_ratio} |"
        )


def detection_per_core(n_frames: int = 12, noise_levels: tuple[float, ...] = (2.0, 8.0)) -> None:
    """ms of CPU per 1080p frame with one OpenCV thread (fps per core = 1000 / ms).

    The noise of each level is drawn in turn from one generator: the default (2, 8) gives the frames
    of every earlier run."""
    sys.path.insert(0, str(ROOT / "tests"))
    from synth import K_TRUE, board_image_in_camera, make_scene  # type: ignore[import-not-found]

    from exocal.vision.detect import detect_board

    cv2.setNumThreads(1)
    scene = make_scene(np.random.default_rng(5), n=n_frames)
    rng = np.random.default_rng(6)
    clean = [board_image_in_camera(scene.board, T, K_TRUE, ss=2) for T in scene.T_board_in_cam]
    print("| image noise [DN] | median CPU per frame [ms] | fps per core | corners found |")
    print("|---|---|---|---|")
    for noise in noise_levels:
        ms, found = [], 0
        for img in clean:
            noisy = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
            t0 = time.process_time()
            obs, _ = detect_board(noisy, scene.board, "edge")
            ms.append(1000 * (time.process_time() - t0))
            found += obs.n_corners
        m = median(ms)
        print(f"| {noise:.0f} | {m:.1f} | {1000 / m:.1f} | {found}/{n_frames * 4 * len(scene.board.ids)} |")
    cv2.setNumThreads(-1)


def synthetic_capture(folder: Path, n: int) -> None:
    """An eye-to-hand capture folder of ``n`` homography-rendered 1080p frames (tests/synth.py's scenes)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from synth import SIZE, board_image_in_camera, make_scene  # type: ignore[import-not-found]

    scene = make_scene(np.random.default_rng(n), n=n)
    (folder / "frames").mkdir(parents=True)
    rng = np.random.default_rng(n + 1)
    recs = []
    for k, T in enumerate(scene.T_board_in_cam):
        img = board_image_in_camera(scene.board, T, scene.K, ss=1)
        img = np.clip(img + rng.normal(0, 2.0, img.shape), 0, 255).astype(np.uint8)
        cv2.imwrite(str(folder / f"frames/{k:04d}.png"), img)
        recs.append({"image": f"frames/{k:04d}.png", "T_hand_in_world": scene.T_hand_in_world[k].tolist()})
    manifest = {
        "format": "exocal.capture/1",
        "mode": scene.mode,
        "board": scene.board.name,
        "camera": {"name": "synthetic", "image_size": list(SIZE), "K": scene.K.tolist(), "dist": None},
        "frames": recs,
    }
    (folder / "capture.json").write_text(json.dumps(manifest))


def sim_row(repeats: int, tmp: Path) -> None:
    print(f"### `exocal solve --sim` (render + detect + solve + pictures), {repeats} run(s)\n")
    print_runs(
        side_by_side({"exocal solve --sim --out OUT": [*EXOCAL, "solve", "--sim", "--out", "{out}"]}, repeats, tmp)
    )
    print(f"\n{load()}\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sim-repeats", type=int, default=1)
    ap.add_argument("--sizes", default="100,500", help="frame counts of the synthetic captures")
    ap.add_argument("--skip-sim", action="store_true")
    ap.add_argument("--only-sim", action="store_true", help="only the `exocal solve --sim` row")
    ap.add_argument(
        "--baseline",
        type=Path,
        help="also run `exocal solve` of this checkout (e.g. /work/main) interleaved with the others",
    )
    ap.add_argument("--only-detection", action="store_true", help="only the detection-per-core rows")
    ap.add_argument("--detection-noise", default="2,8", help="image noise levels [DN] of the detection rows")
    ap.add_argument(
        "--no-precompile", action="store_true", help="do not byte-compile exocal first (each run compiles it)"
    )
    args = ap.parse_args()
    if not args.no_precompile:
        for tree in [ROOT, *([args.baseline.resolve()] if args.baseline is not None else [])]:
            precompile(tree)
    noise_levels = tuple(float(x) for x in args.detection_noise.split(",") if x)
    print("\n## speed (bench/bench_speed.py)\n")
    print(f"{load()}, {os.cpu_count()} cores, python {sys.version.split()[0]}, OpenCV {cv2.__version__}")
    print(f"CPU [s]: user + sys of each process and {'all its descendants' if SUBREAPER else 'its children'}")
    print(f"exocal byte code: {'compiled by each run' if args.no_precompile else 'precompiled (compileall)'}\n")
    if args.only_detection:
        print("### detection per core (1920x1080, even-larger-4x4, corner refinement edge, one OpenCV thread)\n")
        detection_per_core(noise_levels=noise_levels)
        print(f"\n{load()}")
        return
    with tempfile.TemporaryDirectory(prefix="exocal-speed-") as tmp_name:
        tmp = Path(tmp_name)
        if args.only_sim:
            sim_row(args.sim_repeats, tmp)
            return
        rows: dict[str, list[str]] = {"exocal --help": [*EXOCAL, "--help"]}
        cap = import_capture(tmp)
        ref = None
        if cap is not None:
            ref = "opencv_reference.py CAPTURE OUT"
            rows[ref] = [*REFERENCE, str(cap), "{out}"]
            rows["exocal solve CAPTURE --out OUT"] = [*EXOCAL, "solve", str(cap), "--out", "{out}"]
            rows["exocal solve CAPTURE --out OUT --workers 1"] = [
                *EXOCAL,
                "solve",
                str(cap),
                "--out",
                "{out}",
                "--workers",
                "1",
            ]
            rows["exocal solve CAPTURE --out OUT --workers 2"] = [*EXOCAL, "solve", str(cap), "--out", "{out}"]
            rows["exocal solve CAPTURE --out OUT --workers 2"] += ["--workers", "2"]  # a process pool
            if args.baseline is not None:
                rows[f"exocal solve CAPTURE --out OUT ({args.baseline})"] = [
                    f"PYTHONPATH={args.baseline.resolve()}",
                    *EXOCAL,
                    "solve",
                    str(cap),
                    "--out",
                    "{out}",
                ]
        print(f"### whole processes, median of {args.repeats} interleaved runs (real capture: 16 frames 1600x1200)\n")
        print_runs(side_by_side(rows, args.repeats, tmp), ref)
        print(f"\n{load()}\n")
        if not args.skip_sim:
            sim_row(args.sim_repeats, tmp)
        print("### detection per core (1920x1080, even-larger-4x4, corner refinement edge, one OpenCV thread)\n")
        detection_per_core(noise_levels=noise_levels)
        print(f"\n{load()}\n")
        sizes = [int(s) for s in args.sizes.split(",") if s]
        print("### `exocal solve` on synthetic 1080p captures (time linear, memory flat)\n")
        size_rows = {}
        for n in sizes:
            folder = tmp / f"synth-{n}"
            synthetic_capture(folder, n)
            size_rows[f"exocal solve ({n} frames)"] = [*EXOCAL, "solve", str(folder), "--out", "{out}"]
        runs = side_by_side(size_rows, 1, tmp)
        print_runs(runs)
        if len(sizes) >= 2:
            a, b = (runs[f"exocal solve ({n} frames)"][0] for n in (sizes[0], sizes[-1]))
            print(
                f"\n{sizes[-1]} vs {sizes[0]} frames: wall {b.wall_s / a.wall_s:.2f}x, CPU {b.cpu_s / a.cpu_s:.2f}x, "
                f"peak RSS {b.max_rss_mb / a.max_rss_mb:.2f}x (frames {sizes[-1] / sizes[0]:.0f}x)"
            )
        print(f"\n{load()}")


if __name__ == "__main__":
    main()
