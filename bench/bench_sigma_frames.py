"""Honest sigma as frames grow: err / reported 1-sigma of the camera position at 1280x720.

exocal's own MuJoCo Panda, eye_to_hand, the default scene camera at 2/3 scale (1280x720). Poses: the
20 calibration poses of ``examples/panda_calib_poses.json`` with every joint jittered by N(0, 0.03 rad),
one new draw per frame (frame k jitters pose k mod 20). The clean renders are cached on disk
(``--cache``, default ``/tmp/exocal_bench_sigma``) and reused between runs; so are the detections of
each variant (sharp: 2 DN noise, no blur; blurred: 2 DN + 0.5 px Gaussian blur) and noise seed (seed s
draws frame k's noise from ``9000 + k + 100000 s``; seed 0 is the original cache).

Trials of a cell (variant, K given or unknown, N frames): the disjoint N-frame subsets of the rendered
frames, each detected with every noise seed of ``--seeds`` (at most ``--max-trials``). With 320 rendered
frames a 320-frame cell's trials share the poses and differ in the noise only. A static corner-fit bias
is the same in every trial, so its effect does not average over trials: the question is whether the
reported sigma covers it.

Each trial is one ``solve_chain`` (the model chosen as in ``exocal solve``). Columns, from that one solve:
``CR2`` the frame-clustered covariance alone; ``previous floor`` the rule before the estimated floor
(0.75 x the corner residual RMS as a marker-size bias, only where K is free); ``marker pattern only`` the
estimated floor with the marker-size pattern alone; ``shipped`` the solve's own covariance (CR2 + the
floor of :func:`exocal.handeye.chain.static_floor`, or of :func:`exocal.handeye.fk_floor.fk_static_floor`
for an FK-error fit). The final model of each solve is recorded by wrapping both (this script only).
``--jsonl`` appends one row per trial; ``--analyse FILE...`` prints the table from such rows without solving.

Run: ``MUJOCO_GL=egl python -m bench.bench_sigma_frames [--frames 320] [--sizes 20 100 320] [--seeds 0 1 2]``.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from exocal.estimation.uncertainty import static_error_covariance, unmodelled_pattern_covariance
from exocal.handeye import chain, fk_errors
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.vision import detect
from exocal.vision.detect import BoardObservation

ROOT = Path(__file__).resolve().parents[1]
POSES = ROOT / "examples" / "panda_calib_poses.json"
JITTER_RAD = 0.03
VARIANTS = {"sharp": (2.0, 0.0), "blurred": (2.0, 0.5)}  # (sensor noise [DN], blur sigma [px])
PREVIOUS_FACTOR = 0.75  # the rule before the estimated floor: 0.75 x residual RMS, K free only
COLUMNS = ("cr2", "previous", "marker_only", "shipped")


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


def detect_cache(cache: Path, n: int, variant: str, seed: int = 0) -> list[BoardObservation | None]:
    """Detections of frames 0..n-1 with the variant's noise (frame k's seed: 9000 + k + 100000 seed), cached."""
    from exocal import boards
    from exocal.sim.noise import add_sensor_noise
    from exocal.sim.scene import DEFAULT_BOARD

    board = boards.load_board(DEFAULT_BOARD)
    sigma_dn, blur = VARIANTS[variant]
    path = cache / (f"det_{variant}.npz" if seed == 0 else f"det_{variant}_s{seed}.npz")
    done: dict[str, np.ndarray] = dict(np.load(path)) if path.exists() else {}
    out: list[BoardObservation | None] = []
    changed = False
    for k in range(n):
        key = f"{k:04d}"
        if f"{key}_ids" not in done:
            img = cv2.imread(str(cache / "frames" / f"{key}.png"))
            rng = np.random.default_rng(9000 + k + 100000 * seed)
            o, _ = detect.detect_board(add_sensor_noise(img, rng, sigma_dn, blur), board)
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


class FloorRecorder:
    """Wraps ``chain.static_floor`` and ``fk_errors.fk_static_floor`` to keep each call's model, point and normal
    matrix (an FK-error fit's: the chain with its deviations applied, and that chain's own ``(J^T J)^-1``)."""

    def __init__(self) -> None:
        self.calls: list[tuple[chain.ChainModel, np.ndarray, np.ndarray, np.ndarray]] = []
        self._orig = chain.static_floor
        self._orig_fk = fk_errors.fk_static_floor

    def __enter__(self) -> FloorRecorder:
        def recording(model, x, JtJ_inv, static_corner_px=None):  # type: ignore[no-untyped-def]
            out = self._orig(model, x, JtJ_inv, static_corner_px)
            self.calls.append((model, np.array(x), JtJ_inv, out))
            return out

        def recording_fk(pb, x, D, info):  # type: ignore[no-untyped-def]
            out = self._orig_fk(pb, x, D, info)
            model = pb.model(D)
            J = model.jacobian(x)
            self.calls.append((model, np.array(x), np.linalg.inv(J.T @ J), out))
            return out

        chain.static_floor = recording  # type: ignore[assignment]
        fk_errors.fk_static_floor = recording_fk  # type: ignore[assignment]
        return self

    def __exit__(self, *exc: object) -> None:
        chain.static_floor = self._orig  # type: ignore[assignment]
        fk_errors.fk_static_floor = self._orig_fk  # type: ignore[assignment]

    def final(self, T_cam_in_mount: np.ndarray) -> tuple[chain.ChainModel, np.ndarray, np.ndarray, np.ndarray]:
        """The last recorded call at the solve's final solution."""
        for call in reversed(self.calls):
            if np.array_equal(call[0].unknowns(call[1]).T_cam_in_mount, T_cam_in_mount):
                return call
        raise RuntimeError("the final solve's floor call was not recorded")


def _pos_cov_mm2(T_cam_in_mount: np.ndarray, cov_params: np.ndarray) -> list[list[float]]:
    R = T_cam_in_mount[:3, :3]
    return (R @ cov_params[3:6, 3:6] @ R.T * 1e6).tolist()


def trial_row(out: Any, rec: FloorRecorder, c_true: np.ndarray) -> dict[str, Any]:
    """One trial: error, and the camera-position covariance [mm^2] of every column, from one solve."""
    fin = out.refined.unknowns
    model, x, JtJ_inv, floor = rec.final(fin.T_cam_in_mount)
    J, rms = model.jacobian(x), out.refined.rms_px
    grow = chain.marker_growth(model, x)
    labels = np.zeros(len(grow), dtype=np.int64)
    previous = (
        static_error_covariance(J, labels, JtJ_inv, PREVIOUS_FACTOR * rms, grow[:, :, None])
        if model.free_intrinsics
        else np.zeros_like(floor)
    )
    clusters = np.repeat(model.data.frame_index, 2)
    r = model.residuals(x)
    marker_only, theta, sd = unmodelled_pattern_covariance(J, r, grow.reshape(-1, 1), clusters, JtJ_inv)
    cr2 = out.refined.cov_params - floor
    e = (fin.T_cam_in_mount[:3, 3] - c_true) * 1000
    covs = {"cr2": cr2, "previous": cr2 + previous, "marker_only": cr2 + marker_only, "shipped": out.refined.cov_params}
    row: dict[str, Any] = {
        "model": out.model_label,
        "marker_scale": out.marker_scale,
        "err_mm": e.tolist(),
        "ray": fin.T_cam_in_mount[:3, 2].tolist(),
        "rms_px": rms,
        "marker_bias_px": -float(theta[0]),  # + : the corners sit out of their markers (markers look larger)
        "marker_bias_sigma_px": float(sd[0]),
    }
    row.update({f"cov_{k}": _pos_cov_mm2(fin.T_cam_in_mount, v) for k, v in covs.items()})
    return row


def study(cache: Path, n_frames: int, sizes: list[int], seeds: list[int], max_trials: int, jsonl: Path | None) -> None:
    _, truth = render_cache(cache, n_frames)
    c_true, K_true = truth["T_cam_in_world"][:3, 3], truth["K"]
    rows: list[dict[str, Any]] = []
    sink = jsonl.open("a") if jsonl else None
    for variant in VARIANTS:
        obs_by_seed = {s: detect_cache(cache, n_frames, variant, s) for s in seeds}
        for n in sizes:
            plan = [(start, s) for s in seeds for start in range(0, n_frames - n + 1, n)][:max_trials]
            for k_known in (True, False):
                for start, s in plan:
                    obs, idx = obs_by_seed[s], range(start, start + n)
                    opts = SolveOptions(K_hint=K_true if k_known else None, fix_intrinsics=k_known)
                    with FloorRecorder() as rec:
                        out = solve_chain(
                            [obs[i] for i in idx], [truth["T_hand_in_world"][i] for i in idx], (1280, 720), opts
                        )
                    row = {"variant": variant, "K": "given" if k_known else "unknown", "n": n, "start": start}
                    row.update({"seed": s, **trial_row(out, rec, c_true)})
                    rows.append(row)
                    if sink:
                        sink.write(json.dumps(row) + "\n")
                        sink.flush()
    if sink:
        sink.close()
    print_table(rows)


def print_table(rows: list[dict[str, Any]]) -> None:
    """Per cell: trials, RMS error, mean error along the ray, the estimated marker bias, and for every
    column the RMS reported sigma, err/sigma (RMS error / RMS sigma) and the 10-90 % range of the trials'
    own err/sigma."""
    cells: dict[tuple[str, str, int], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        cells[(r["variant"], r["K"], r["n"])].append(r)
    head = " | ".join(f"{c}: sigma [mm], err/sigma (10-90 %)" for c in COLUMNS)
    first = "| variant | K | frames | trials | camera err RMS [mm] | mean err along ray [mm] | marker bias [px] | "
    print("\n" + first + head + " |")
    print("|---|---|---|---|---|---|---|" + "---|" * len(COLUMNS))
    for (variant, K, n), rs in sorted(cells.items(), key=lambda kv: (kv[0][0] != "sharp", kv[0][1], kv[0][2])):
        e = np.array([r["err_mm"] for r in rs])
        en = np.linalg.norm(e, axis=1)
        along = np.sum(e * np.array([r["ray"] for r in rs]), axis=1)
        rms = float(np.sqrt(np.mean(en**2)))
        bias = np.mean([r["marker_bias_px"] for r in rs])
        line = f"| {variant} | {K} | {n} | {len(rs)} | {rms:.4f} | {along.mean():+.4f} | {bias:+.3f} |"
        for c in COLUMNS:
            sig = np.array([np.sqrt(np.trace(np.array(r[f"cov_{c}"]))) for r in rs])
            q10, q90 = np.quantile(en / sig, [0.1, 0.9])
            line += f" {np.sqrt(np.mean(sig**2)):.4f}, **{rms / np.sqrt(np.mean(sig**2)):.2f}** ({q10:.2f}-{q90:.2f}) |"
        print(line, flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/exocal_bench_sigma"))
    ap.add_argument("--frames", type=int, default=320)
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 100, 320])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="noise seeds (detections cached per seed)")
    ap.add_argument("--max-trials", type=int, default=16, help="trials per cell at most")
    ap.add_argument("--jsonl", type=Path, default=None, help="append one JSON row per trial")
    ap.add_argument("--analyse", type=Path, nargs="+", default=None, help="print the table of saved rows")
    ap.add_argument("--render-only", action="store_true")
    args = ap.parse_args()
    if args.analyse:
        print_table([json.loads(line) for f in args.analyse for line in f.read_text().splitlines() if line.strip()])
        return
    if args.render_only:
        render_cache(args.cache, args.frames)
        return
    study(args.cache, args.frames, args.sizes, args.seeds, args.max_trials, args.jsonl)


if __name__ == "__main__":
    main()
