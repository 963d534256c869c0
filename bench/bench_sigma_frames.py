"""Honest sigma as frames grow: err / reported 1-sigma of the camera position at 1280x720.

exocal's own MuJoCo Panda, eye_to_hand, the default scene camera at 2/3 scale (1280x720). Poses: the
20 calibration poses of ``examples/panda_calib_poses.json`` with every joint jittered by N(0, 0.03 rad),
one new draw per frame (frame k jitters pose k mod 20). The clean renders are cached on disk
(``--cache``, default ``/tmp/exocal_bench_sigma``) and reused between runs; so are the detections of
each variant (sharp: 2 DN noise, no blur; blurred: 2 DN + 0.5 px Gaussian blur).

Trials: the rendered frames are split into disjoint subsets of N frames (20 -> N/20 trials per
variant, ...), each solved with K given (the true K) and K unknown. A static corner-fit bias is the
same in every subset, so its effect does not average over trials: the question is whether the
reported sigma covers it.

Run: ``MUJOCO_GL=egl python -m bench.bench_sigma_frames [--frames 320] [--sizes 20 100 320]``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from exocal.handeye import chain
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.vision import detect
from exocal.vision.detect import BoardObservation

ROOT = Path(__file__).resolve().parents[1]
POSES = ROOT / "examples" / "panda_calib_poses.json"
JITTER_RAD = 0.03
VARIANTS = {"sharp": (2.0, 0.0), "blurred": (2.0, 0.5)}  # (sensor noise [DN], blur sigma [px])


def _scene():  # type: ignore[no-untyped-def]
    from exocal.sim import camera as simcam
    from exocal.sim.scene import RobotScene

    return RobotScene(camera=simcam.DEFAULT_CAMERA.scaled(2 / 3))


def jittered_poses(n: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """(n, 7) [rad]: pose k mod 20 of the example list, every joint jittered (seed 7000 + k)."""
    from exocal.sim.capture import load_pose_list

    base = np.asarray(load_pose_list(POSES).poses)
    out = []
    for k in range(n):
        rng = np.random.default_rng(7000 + k)
        out.append(np.clip(base[k % len(base)] + rng.normal(0, JITTER_RAD, 7), lower + 1e-3, upper - 1e-3))
    return np.array(out)


def render_cache(cache: Path, n: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Render the first ``n`` poses into ``cache/frames`` (those already there are kept); (poses, truth)."""
    scene = _scene()
    try:
        q = jittered_poses(n, scene.lower_rad, scene.upper_rad)
        (cache / "frames").mkdir(parents=True, exist_ok=True)
        t0, made = time.perf_counter(), 0
        for k, qk in enumerate(q):
            p = cache / "frames" / f"{k:04d}.png"
            if not p.exists():
                tmp = p.with_suffix(".tmp.png")
                cv2.imwrite(str(tmp), scene.render(qk))
                tmp.rename(p)
                made += 1
        if made:
            print(f"rendered {made} frames in {time.perf_counter() - t0:.0f} s ({cache / 'frames'})")
        truth = {
            "T_cam_in_world": scene.camera.T_cam_in_world.copy(),
            "K": np.asarray(scene.camera.K).copy(),
            "T_hand_in_world": np.array([scene.T_hand_in_world(qk) for qk in q]),
        }
    finally:
        scene.close()
    return q, truth


def detect_cache(cache: Path, n: int, variant: str) -> list[BoardObservation | None]:
    """Detections of frames 0..n-1 with the variant's noise (frame k's noise seed: 9000 + k), cached."""
    from exocal import boards
    from exocal.sim.noise import add_sensor_noise
    from exocal.sim.scene import DEFAULT_BOARD

    board = boards.load_board(DEFAULT_BOARD)
    sigma_dn, blur = VARIANTS[variant]
    path = cache / f"det_{variant}.npz"
    done: dict[str, np.ndarray] = dict(np.load(path)) if path.exists() else {}
    out: list[BoardObservation | None] = []
    changed = False
    for k in range(n):
        key = f"{k:04d}"
        if f"{key}_ids" not in done:
            img = cv2.imread(str(cache / "frames" / f"{key}.png"))
            o, _ = detect.detect_board(add_sensor_noise(img, np.random.default_rng(9000 + k), sigma_dn, blur), board)
            done[f"{key}_ids"], done[f"{key}_obj"], done[f"{key}_img"] = o.ids, o.object_points_m, o.image_points_px
            done[f"{key}_mpx"] = np.array(o.marker_px)
            changed = True
        ids = done[f"{key}_ids"]
        out.append(
            BoardObservation(board, ids, done[f"{key}_obj"], done[f"{key}_img"], float(done[f"{key}_mpx"]))
            if len(ids)
            else None
        )
    if changed:
        np.savez(path, **done)
    return out


def study(cache: Path, n_frames: int, sizes: list[int]) -> None:
    _, truth = render_cache(cache, n_frames)
    c_true = truth["T_cam_in_world"][:3, 3]
    shipped = chain.STATIC_CORNER_FACTOR
    K_true = truth["K"]
    print(
        f"\n## honest sigma vs frames, 1280x720 sim Panda eye_to_hand, {n_frames} rendered frames "
        f"(joints jittered {JITTER_RAD} rad), disjoint subsets as trials; static floor {shipped} x residual RMS"
    )
    print(
        "| variant | K | frames | trials | camera err RMS [mm] | mean err along ray [mm] "
        "| 1-sigma without floor [mm] | err/sigma | 1-sigma with floor [mm] | err/sigma |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for variant in VARIANTS:
        obs = detect_cache(cache, n_frames, variant)
        for k_known in (True, False):
            for n in sizes:
                errs, along = [], []
                sig: dict[float, list[float]] = {0.0: [], shipped: []}
                for start in range(0, n_frames - n + 1, n):
                    idx = range(start, start + n)
                    opts = SolveOptions(K_hint=K_true if k_known else None, fix_intrinsics=k_known)
                    for floor in (0.0, shipped):
                        chain.STATIC_CORNER_FACTOR = floor
                        out = solve_chain(
                            [obs[i] for i in idx], [truth["T_hand_in_world"][i] for i in idx], (1280, 720), opts
                        )
                        sig[floor].append(out.sigma_cam_in_mount.pos_mm)
                    chain.STATIC_CORNER_FACTOR = shipped
                    e = (out.T_cam_in_mount[:3, 3] - c_true) * 1000
                    ray = out.T_cam_in_mount[:3, 2]  # optical axis in the world
                    errs.append(float(np.linalg.norm(e)))
                    along.append(float(e @ ray))
                rms = float(np.sqrt(np.mean(np.square(errs))))
                s0, s1 = (float(np.sqrt(np.mean(np.square(sig[f])))) for f in (0.0, shipped))
                print(
                    f"| {variant} | {'given' if k_known else 'unknown'} | {n} | {len(errs)} | {rms:.3f} "
                    f"| {np.mean(along):+.3f} | {s0:.3f} | {rms / s0:.2f} | {s1:.3f} | {rms / s1:.2f} |",
                    flush=True,
                )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/exocal_bench_sigma"))
    ap.add_argument("--frames", type=int, default=320)
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 100, 320])
    ap.add_argument("--render-only", action="store_true")
    args = ap.parse_args()
    if args.render_only:
        render_cache(args.cache, args.frames)
        return
    study(args.cache, args.frames, args.sizes)


if __name__ == "__main__":
    main()
