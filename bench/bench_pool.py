"""Benchmark of pooled PnP on the YAM bimanual sim (1080p, 3x3 coarse boards, camera ~1.2 m).

Run: ``python -m bench.bench_pool [--seeds 5] [--frames 30]``. For each seed, 30 frames of the
static scene with independent sensor noise; per arm: camera-in-base error of the pooled solve
(top-10 of a 30-frame history) vs the best and the median single frame, the reported 1-sigma
vs the measured error, pooled-solve time and the per-frame loop's time (one core; the loop is
exocal.baseboard.tracker.Tracker, the one pool-pnp and bimanual run).
Variants: pooling on the frames' mean image (exocal default) vs on the union of their corners;
corners refit from edges (exocal default) vs detector corners only; a noisier sensor (12 DN); and
a 0.5 px Gaussian lens blur on the render (edge-fit corners of these small, tightly spaced markers
are then biased by the neighbouring edges: a static error no pooling removes).
"best single" is picked with the ground truth; "lowest-rms single" is the frame a user would pick.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np
from rich.console import Console
from rich.table import Table

from exocal.baseboard.covariance import cam_in_base_cov
from exocal.baseboard.pooled import POOLINGS, ArmPooler
from exocal.baseboard.station import Station, StationArm, load_station
from exocal.baseboard.tracker import PoolOptions, Tracker
from exocal.estimation.uncertainty import sigma_from_cov
from exocal.geometry import se3
from exocal.vision.detect import detect_boards

STATION = os.path.join(os.path.dirname(__file__), "..", "examples", "station_bimanual.json")


def run_variant(
    scene, station: Station, seeds: int, frames: int, noise_dn: float, corners: str, pooling: str = "photometric"
) -> list[dict]:
    K, dist = np.asarray(scene.intrinsics.K), np.zeros(5)
    # the noise-free render's estimate: what every frame shares (the static part of the error)
    clean_img = scene.render_clean()
    clean_obs = detect_boards(clean_img, station.boards, corner_refine=corners)
    clean = {}
    for n, o in clean_obs.items():
        pc = ArmPooler(station.arms[n].T_board_in_base, K, dist, 1)
        pc.add("clean", o)
        clean[n] = pc.solve(1).T_cam_in_base
    rows = []
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        # the per-frame loop exocal pool-pnp / bimanual run (timed per frame: detection, edge refit, PnP)
        tracker = Tracker(list(station.arms.values()), scene.intrinsics, 30, PoolOptions(corners, pooling))
        frame_times = []
        for label, img in scene.frames(frames, rng, noise_dn=noise_dn):
            t0 = time.perf_counter()
            tracker.add(label, img)
            frame_times.append(time.perf_counter() - t0)
        for n, p in tracker.poolers.items():
            arm: StationArm = station.arms[n]
            truth = scene.truth.T_cam_in_base(n)
            t0 = time.perf_counter()
            res = p.solve(10)
            t_pool = time.perf_counter() - t0
            t0 = time.perf_counter()
            p30 = ArmPooler(arm.T_board_in_base, K, dist, 30, pooling=pooling)
            for f in p.history.frames:
                p30.history.add(f)
            p30.solve(30)
            t_pool30 = time.perf_counter() - t0
            lowest_rms = min(p.history.frames, key=lambda f: f.rms_px)
            singles = [
                se3.pose_error(se3.compose(arm.T_board_in_base, se3.invert(f.T_board_in_cam)), truth)[0]
                for f in p.history.frames
            ]
            rows.append(
                {
                    "seed": seed,
                    "arm": n,
                    "pooled_mm": se3.pose_error(res.T_cam_in_base, truth)[0],
                    "best_mm": float(np.min(singles)),
                    "lowest_rms_mm": se3.pose_error(
                        se3.compose(arm.T_board_in_base, se3.invert(lowest_rms.T_board_in_cam)), truth
                    )[0],
                    "median_mm": float(np.median(singles)),
                    "sigma_mm": res.sigma.pos_mm,
                    "sigma_ind_mm": res.sigma_independent.pos_mm,
                    "sigma_noise_mm": sigma_from_cov(
                        cam_in_base_cov(
                            arm.T_board_in_base, res.pooled.T_board_in_cam, res.pooled.cov6 - res.pooled.cov6_static
                        )
                    ).pos_mm,
                    "method": res.pooled.method,
                    "blur_px": res.pooled.photometric.blur_px if res.pooled.photometric is not None else float("nan"),
                    "t_pool_ms": t_pool * 1000,
                    "t_pool30_ms": t_pool30 * 1000,
                    "t_frame_ms": float(np.median(frame_times)) * 1000,
                    "rms_px": res.pooled.rms_px,
                    "pooled_vs_clean_mm": se3.pose_error(res.T_cam_in_base, clean[n])[0],
                    "median_vs_clean_mm": float(
                        np.median(
                            [
                                se3.pose_error(
                                    se3.compose(arm.T_board_in_base, se3.invert(f.T_board_in_cam)), clean[n]
                                )[0]
                                for f in p.history.frames
                            ]
                        )
                    ),
                    "clean_mm": se3.pose_error(clean[n], truth)[0],
                }
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--frames", type=int, default=30)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    from exocal.sim.yam import NOISE_DN, YamScene

    station = load_station(STATION)
    scene = YamScene(station, lens_blur_px=0.0)
    scene.render_clean()
    blurred = YamScene(station, lens_blur_px=0.5)  # the YAM sim's default (exocal.sim.yam.LENS_BLUR_PX)
    blurred.render_clean()
    console = Console(width=320)
    t = Table(
        title=f"pooled PnP, YAM sim 1920x1080, 3x3 coarse boards ~1.2 m, {args.seeds} seeds x {args.frames} frames"
    )
    for c in (
        "variant", "arm", "pooled mm", "best single", "lowest-rms single", "median single", "median/pooled",
        "sigma mm", "err/sigma", "noise sigma", "indep. sigma", "ran", "blur px",
        "noise-free mm", "pooled-nf", "median-nf",
        "pool top-10 ms", "pool 30 ms", "frame ms",
    ):  # fmt: skip
        t.add_column(c, justify="right")
    variants = []
    for label, sc in (("sharp", scene), ("0.5 px lens blur", blurred)):
        for noise in (NOISE_DN, 12.0):
            for pooling in POOLINGS:
                variants.append((f"{label}, {noise:g} DN, {pooling}", sc, noise, "edge", pooling))
    variants.append((f"sharp, {NOISE_DN:g} DN, cornerSubPix, corner_union", scene, NOISE_DN, "subpix", "corner_union"))
    for name, sc, noise, corners, pooling in variants:
        rows = run_variant(sc, station, args.seeds, args.frames, noise, corners, pooling)
        for arm in station.arms:
            r = [x for x in rows if x["arm"] == arm]
            pooled = np.array([x["pooled_mm"] for x in r])
            sig = np.array([x["sigma_mm"] for x in r])
            med = np.array([x["median_mm"] for x in r])
            t.add_row(
                name,
                arm,
                f"{np.mean(pooled):.2f}",
                f"{np.mean([x['best_mm'] for x in r]):.2f}",
                f"{np.mean([x['lowest_rms_mm'] for x in r]):.2f}",
                f"{np.mean(med):.2f}",
                f"{np.mean(med) / np.mean(pooled):.2f}",
                f"{np.mean(sig):.2f}",
                f"{np.sqrt(np.mean(pooled**2)) / np.mean(sig):.2f}",
                f"{np.mean([x['sigma_noise_mm'] for x in r]):.3f}",
                f"{np.mean([x['sigma_ind_mm'] for x in r]):.2f}",
                "/".join(sorted({x["method"] for x in r})),
                f"{np.nanmean([x['blur_px'] for x in r]):.2f}" if any(np.isfinite(x["blur_px"]) for x in r) else "-",
                f"{np.mean([x['clean_mm'] for x in r]):.2f}",
                f"{np.mean([x['pooled_vs_clean_mm'] for x in r]):.3f}",
                f"{np.mean([x['median_vs_clean_mm'] for x in r]):.3f}",
                f"{np.max([x['t_pool_ms'] for x in r]):.1f}",
                f"{np.max([x['t_pool30_ms'] for x in r]):.1f}",
                f"{np.median([x['t_frame_ms'] for x in r]):.1f}",
            )
    console.print(t)
    console.print(
        "errors: camera position in the arm base vs ground truth, mean over seeds; err/sigma = RMS pooled error / "
        "mean reported 1-sigma (target 0.5-2); noise-free = error of the noise-free render's single-frame estimate "
        "(shared by every "
        "frame); pooled-nf / median-nf = distance of the pooled / median single estimate from it (the per-frame "
        "noise part); frame = exocal's per-frame loop (baseboard.tracker: detection + edge refit of both boards, "
        "single-frame PnP, patch crop), one core, median"
    )


if __name__ == "__main__":
    main()
