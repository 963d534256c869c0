"""Benchmark of ChArUco corner accuracy: exact renders and the real ABB images.

Run: ``python -m bench.bench_charuco [--poses 40] [--realdata DIR]``.

* Exact renders: the board's print through a known pose (exocal.boards.render: area sampling,
  3x3 samples per pixel, a Gaussian lens blur), 8-bit quantised with sensor noise; each
  detected chessboard corner is compared with its true projection. Corner errors [px]
  (median / RMS / max) of OpenCV's CharucoDetector corners vs exocal's saddle refinement.
* Real images (industrial_calibration's test_set_charuco, 16 frames, K from cal_data.yaml, no
  distortion given): median per-frame PnP RMS of the same two, and of marker corners only
  (a GridBoard-style observation of the same markers).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import cv2
import numpy as np

from exocal import boards
from exocal.boards.render import BoardRenderer
from exocal.geometry import se3
from exocal.schema import BoardSpec
from exocal.vision import detect, pnp

_ROOT = Path(__file__).resolve().parents[1]
#: ``../shared`` beside the main checkout (a worktree under /work/wt sits one level deeper).
REALDATA = next(
    (p / "shared" / "realdata" / "industrial_calibration_charuco_abb" for p in (_ROOT.parent, _ROOT.parent.parent)
     if (p / "shared" / "realdata").is_dir()),
    _ROOT.parent / "shared" / "realdata" / "industrial_calibration_charuco_abb",
)  # fmt: skip
SIZE = (1280, 960)
K = np.array([[1100.0, 0.0, 640.5], [0.0, 1100.0, 479.5], [0.0, 0.0, 1.0]])
METHODS = ("opencv", "saddle")


def random_pose(rng: np.random.Generator, spec: BoardSpec) -> np.ndarray:
    """A board pose that keeps it in view: 0.35-0.7 m away, tilted up to ~45 deg."""
    z = rng.uniform(0.35, 0.7)
    tilt = rng.uniform(-0.75, 0.75, size=2)
    R = se3.rpy_to_R([np.pi + tilt[0], tilt[1], rng.uniform(-np.pi, np.pi)])
    lim = 0.25 * z
    return se3.make_T(R, [rng.uniform(-lim, lim), rng.uniform(-lim * 0.7, lim * 0.7), z])


def render(spec: BoardSpec, T: np.ndarray, blur_px: float, noise_dn: float, rng: np.random.Generator) -> np.ndarray:
    r = BoardRenderer(spec, (0, 0), (SIZE[1], SIZE[0]), K, np.zeros(5))
    img = 30.0 + 200.0 * r.render(T, blur_px)
    img = img + rng.normal(0.0, noise_dn, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def render_errors(spec: BoardSpec, n_poses: int, blur_px: float, noise_dn: float, seed: int = 0) -> dict[str, list]:
    rng = np.random.default_rng(seed)
    geo = boards.geometry(spec)
    errs: dict[str, list] = {m: [] for m in METHODS}
    for _ in range(n_poses):
        T = random_pose(rng, spec)
        truth = pnp.project(geo.points, T, K, np.zeros(5))
        if truth.min() < 10 or truth[:, 0].max() > SIZE[0] - 10 or truth[:, 1].max() > SIZE[1] - 10:
            continue
        img = render(spec, T, blur_px, noise_dn, rng)
        det = detect.detect_markers(img, spec.dictionary, refine_boards=[spec])
        for m in METHODS:
            o = detect.observe(det, spec, img, m)
            if o.n_corners:
                errs[m].append(np.linalg.norm(o.image_points_px - truth[o.ids], axis=1))
    return errs


def real_rms(folder: Path) -> dict[str, list[float]]:
    # the two things needed of cal_data.yaml (no YAML parser: exocal does not depend on one)
    text = (folder / "cal_data.yaml").read_text()
    i = {k: float(v) for k, v in re.findall(r"^\s+(fx|fy|cx|cy):\s*([-+0-9.eE]+)", text, flags=re.M)}
    Kr = np.array([[i["fx"], 0, i["cx"]], [0, i["fy"], i["cy"]], [0, 0, 1.0]])
    images = re.findall(r"image:\s*(\S+)", text)
    spec = boards.load_board("charuco-5x7-36mm")
    out: dict[str, list[float]] = {m: [] for m in (*METHODS, "markers")}
    geo = boards.geometry(spec)
    for name in images:
        img = cv2.imread(str(folder / name))
        det = detect.detect_markers(img, spec.dictionary, refine_boards=[spec])
        for m in METHODS:
            o = detect.observe(det, spec, img, m)
            if o.n_corners >= 6:
                out[m].append(
                    pnp.solve_pnp(o.object_points_m, o.image_points_px, Kr, np.zeros(5), covariance=False).rms_px
                )
        mask = np.isin(det.ids, spec.ids)
        if mask.sum() >= 2:
            obj = geo.marker_points(det.ids[mask])
            out["markers"].append(
                pnp.solve_pnp(obj, det.corners_px[mask].reshape(-1, 2), Kr, np.zeros(5), covariance=False).rms_px
            )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=40)
    ap.add_argument("--realdata", type=Path, default=REALDATA)
    args = ap.parse_args()
    print("## ChArUco corners (python -m bench.bench_charuco)")
    print(f"exact renders {SIZE[0]}x{SIZE[1]}, f = {K[0, 0]:.0f} px, {args.poses} random poses 0.35-0.7 m, +-43 deg")
    print("| board | blur [px] | noise [DN] | method | corners | median [px] | RMS [px] | max [px] |")
    print("|---|---|---|---|---|---|---|---|")
    for name in ("charuco-5x7-36mm", "charuco-a4-6x8-25mm"):
        spec = boards.load_board(name)
        for blur, noise in ((0.0, 0.0), (0.5, 2.0), (1.0, 2.0)):
            errs = render_errors(spec, args.poses, blur, noise)
            for m in METHODS:
                e = np.concatenate(errs[m]) if errs[m] else np.zeros(0)
                if len(e):
                    print(
                        f"| {name} | {blur:.1f} | {noise:.0f} | {m} | {len(e)} | {np.median(e):.4f} | "
                        f"{np.sqrt(np.mean(e**2)):.4f} | {e.max():.3f} |"
                    )
    if (args.realdata / "cal_data.yaml").is_file():
        rms = real_rms(args.realdata)
        print("\nreal ABB images (16 frames, K from cal_data.yaml, no distortion): per-frame PnP RMS [px]")
        print("| corners | frames | median | mean | max |")
        print("|---|---|---|---|---|")
        for m, v in rms.items():
            a = np.asarray(v)
            print(f"| {m} | {len(a)} | {np.median(a):.3f} | {a.mean():.3f} | {a.max():.3f} |")
    else:
        print(f"\nreal-data part skipped: {args.realdata} not found")


if __name__ == "__main__":
    main()
