"""Hand-eye benchmarks on the simulated Panda: accuracy vs OpenCV, honest sigma, speed, print scale.

Run: ``MUJOCO_GL=egl python -m bench.bench_solve [--trials 30]`` (part of ``make bench``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from exocal.geometry import se3
from exocal.handeye import closed_form as handeye
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.vision import detect, intrinsics, pnp

ROOT = Path(__file__).resolve().parents[1]
POSES = ROOT / "examples" / "panda_calib_poses.json"


def _scene(board_scale: float = 1.0):  # type: ignore[no-untyped-def]
    from exocal.sim.capture import CAPTURE_SAMPLES
    from exocal.sim.scene import RobotScene

    return RobotScene(board_scale=board_scale, offscreen_samples=CAPTURE_SAMPLES), _POSES_Q  # as `solve --sim`


def _load_poses() -> np.ndarray:
    from exocal.sim.capture import load_pose_list

    return np.asarray(load_pose_list(POSES).poses)


_POSES_Q = _load_poses()


def _clean_renders(board_scale: float = 1.0):  # type: ignore[no-untyped-def]
    scene, q = _scene(board_scale)
    try:
        imgs = [scene.render(qi) for qi in q]
        Th = [scene.T_hand_in_world(qi) for qi in q]
        truth = (scene.camera.T_cam_in_world.copy(), np.asarray(scene.T_board_in_hand).copy(), scene.camera.K.copy())
        board = scene.board
    finally:
        scene.close()
    return imgs, Th, truth, board


def _detect(imgs, board, rng, sigma_dn=2.0, blur=0.5):  # type: ignore[no-untyped-def]
    from exocal.sim.noise import add_sensor_noise

    obs = []
    for im in imgs:
        o, _ = detect.detect_board(add_sensor_noise(im, rng, sigma_dn, blur), board)
        obs.append(o if o.n_corners else None)
    return obs


def accuracy_vs_opencv(  # type: ignore[no-untyped-def]
    imgs, Th, truth, board, seeds: int = 5, sigma_dn: float = 2.0, blur: float = 0.5, joint_noise_rad: float = 0.0
) -> None:
    """exocal vs OpenCV's 7 closed forms on the same detections, mean over ``seeds`` noise draws."""
    from exocal.geometry.kinematics import panda

    T_cam, T_bh, K_true = truth
    arm = panda()
    rows: dict[str, list[tuple[float, float]]] = {m: [] for m in ("exocal", *handeye.ALL_METHODS)}
    extra = []
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        obs = _detect(imgs, board, rng, sigma_dn, blur)
        # robot FK errors: the recorded joints differ from the rendered ones
        q_rec = [q + rng.normal(0, joint_noise_rad, 7) for q in _POSES_Q] if joint_noise_rad else list(_POSES_Q)
        Th_k = [arm.T_hand_in_world(q) for q in q_rec]
        t0 = time.perf_counter()
        out = solve_chain(obs, Th_k, (1920, 1080), SolveOptions(), joint_positions=q_rec, robot=arm)
        t_solve = time.perf_counter() - t0
        rows["exocal"].append(se3.pose_error(out.T_cam_in_mount, T_cam))
        extra.append(
            (se3.pose_error(out.T_board_in_mount, T_bh)[0], (out.K[0, 0] - K_true[0, 0]) / K_true[0, 0] * 100,
             out.rms_px, out.sigma_cam_in_mount.pos_mm, out.sigma_cam_in_mount.rot_deg, t_solve,
             out.fk_sigma_pos_mm or 0.0)
        )  # fmt: skip
        used = [i for i, o in enumerate(obs) if o is not None]
        fit = intrinsics.calibrate(
            [obs[i].object_points_m for i in used], [obs[i].image_points_px for i in used], (1920, 1080)
        )
        T_pnp = [
            pnp.solve_pnp(obs[i].object_points_m, obs[i].image_points_px, fit.K, fit.dist).T_board_in_cam for i in used
        ]
        B = [handeye.chain_motion(Th_k[i], "eye_to_hand") for i in used]
        for m in handeye.ALL_METHODS:
            rows[m].append(se3.pose_error(handeye.closed_form(m, B, T_pnp).T_cam_in_mount, T_cam))
    e = np.mean(extra, axis=0)
    print(
        f"\n## accuracy, sim ({len(Th)} poses, sensor noise {sigma_dn} DN + {blur} px blur, "
        f"joint noise {joint_noise_rad} rad), mean over {seeds} noise seeds"
    )
    print(
        f"exocal: board-in-hand {e[0]:.3f} mm, fx err {e[1]:+.4f} %, RMS {e[2]:.3f} px, reported camera 1-sigma "
        f"{e[3]:.3f} mm / {e[4]:.4f} deg, estimated FK error {e[6]:.3f} mm, solve {e[5]:.2f} s"
    )
    print("camera pose error vs truth (mean over seeds), OpenCV closed forms use calibrateCamera K + per-frame PnP:")
    for m, v in rows.items():
        p, r = np.mean(v, axis=0)
        print(f"  {m:<11s}: {p:8.3f} mm / {r:.4f} deg")
    best = min(float(np.mean([p for p, _ in rows[m]])) for m in handeye.ALL_METHODS)
    best_rot = min(float(np.mean([r for _, r in rows[m]])) for m in handeye.ALL_METHODS)
    ours = np.mean(rows["exocal"], axis=0)
    print(f"best OpenCV / exocal: position {best / ours[0]:.1f}x, rotation {best_rot / ours[1]:.1f}x")


def honest_sigma(trials: int, jitter_rad: float = 0.03, joint_noise_rad: float = 0.0) -> None:
    """Each trial re-renders the pose list with every joint jittered (N(0, jitter)) and new sensor noise,
    so both the random and the view-dependent (texture sampling, blur) corner errors change between trials."""
    from exocal.geometry import kinematics
    from exocal.sim.noise import add_sensor_noise

    scene, q = _scene()
    T_cam = scene.camera.T_cam_in_world.copy()
    errs, sig, rot_errs, rot_sig = [], [], [], []
    try:
        for k in range(trials):
            rng = np.random.default_rng(2000 + k)
            qk = np.clip(q + rng.normal(0, jitter_rad, q.shape), scene.lower_rad + 1e-3, scene.upper_rad - 1e-3)
            for qi in qk:
                kinematics.check_joint_limits(scene, qi)
            obs = []
            for qi in qk:
                o, _ = detect.detect_board(add_sensor_noise(scene.render(qi), rng), scene.board)
                obs.append(o if o.n_corners else None)
            q_rec = [qi + rng.normal(0, joint_noise_rad, len(qi)) for qi in qk]
            Th = [scene.T_hand_in_world(qi) for qi in q_rec]
            out = solve_chain(obs, Th, (1920, 1080), SolveOptions(), joint_positions=q_rec, robot=scene)
            errs.append((out.T_cam_in_mount[:3, 3] - T_cam[:3, 3]) * 1000)
            sig.append(out.sigma_cam_in_mount.pos_xyz_mm)
            rot_errs.append(np.degrees(se3.R_to_rotvec(T_cam[:3, :3].T @ out.T_cam_in_mount[:3, :3])))
            rot_sig.append(out.sigma_cam_in_mount.rot_xyz_deg)
    finally:
        scene.close()
    e, s_ = np.array(errs), np.array(sig)
    re, rs = np.array(rot_errs), np.array(rot_sig)
    rms_e = np.sqrt((e**2).mean(0))
    rms_r = np.sqrt((re**2).mean(0))
    print(
        f"\n## honest uncertainty over {trials} trials (joints jittered {jitter_rad} rad, new renders and noise; "
        f"FK error: recorded joints off by N(0, {joint_noise_rad}) rad)"
    )
    print(
        f"camera position: RMS error xyz [mm] {np.round(rms_e, 4)}, mean reported 1-sigma {np.round(s_.mean(0), 4)}, "
        f"ratio {np.round(rms_e / s_.mean(0), 2)}; |error| RMS {np.sqrt((e**2).sum(1).mean()):.4f} mm vs "
        f"reported {np.sqrt((s_**2).sum(1).mean()):.4f} mm"
    )
    print(
        f"camera rotation: RMS error xyz [deg] {np.round(rms_r, 5)}, mean reported {np.round(rs.mean(0), 5)}, "
        f"ratio {np.round(rms_r / rs.mean(0), 2)}"
    )
    print(
        f"mean error vector [mm] {np.round(e.mean(0), 4)} (bias), max |error| {np.linalg.norm(e, axis=1).max():.4f} mm"
    )


def speed() -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    import synth  # type: ignore[import-not-found]

    print("\n## speed of the solve step (after detection), synthetic projected corners, 0.2 px noise")
    for n in (20, 100, 500):
        rng = np.random.default_rng(n)
        s = synth.make_scene(rng, n)
        obs = synth.observations(s, rng, 0.2)
        t0 = time.perf_counter()
        out = solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions())
        dt = time.perf_counter() - t0
        print(
            f"  {n:4d} frames: {dt:.2f} s (camera err {se3.pose_error(out.T_cam_in_mount, s.T_cam_in_mount)[0]:.3f} mm)"
        )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        r = subprocess.run(
            [str(Path(sys.executable).parent / "exocal"), "solve", "--sim", "--out", tmp],
            capture_output=True,
            text=True,
        )
        print(f"  exocal solve --sim end to end: {time.perf_counter() - t0:.1f} s (exit {r.returncode})")


def print_scale() -> None:
    print("\n## board printed at 97 % (sim renders the board at 0.97 x spec)")
    res = {}
    for scale in (1.0, 0.97):
        imgs, Th, truth, board = _clean_renders(scale)
        obs = _detect(imgs, board, np.random.default_rng(7))
        out = solve_chain(obs, Th, (1920, 1080), SolveOptions())
        pos, rot = se3.pose_error(out.T_cam_in_mount, truth[0])
        res[scale] = pos
        print(
            f"  print {scale * 100:.0f} %: estimated scale {out.board_scale * 100:.3f} % +/- "
            f"{(out.board_scale_sigma or 0) * 100:.3f} %, camera {pos:.3f} mm / {rot:.4f} deg; "
            f"warnings: {[w for w in out.warnings if 'printed' in w]}"
        )
    print(f"  camera error ratio (97 % / 100 %): {res[0.97] / max(res[1.0], 1e-9):.2f}")


def forced_sim_models() -> list[tuple[str, SolveOptions]]:
    """bench_realdata's forced single models that apply to the sim (its capture gives no K to fix); the sim records
    joints, so each FK-error model is forced with each of its two priors (`--fk-prior`), as the default scores both."""
    from bench.bench_realdata import FORCED

    out = []
    for label, kw in FORCED:
        if "--fix-intrinsics" in label:
            continue
        if not kw["model_fk_errors"]:
            out.append((label, SolveOptions(**kw)))  # type: ignore[arg-type]
            continue
        for prior in ("joints", "hand_pose"):
            named = label.replace("--fk-errors", f"--fk-errors --fk-prior {prior.replace('_', '-')}")
            out.append((named, SolveOptions(**kw, fk_prior=prior)))  # type: ignore[arg-type]
    return out


def model_selection_vs_forced(  # type: ignore[no-untyped-def]
    imgs,
    Th,
    truth,
    board,
    joint_noise_rad: float = 0.0,
    seed: int = 0,
    joint_offset_rad: float = 0.0,
    scores_out: dict[str, float] | None = None,
) -> float:
    """4-fold held-out RMS of the default (model chosen by held-out prediction) vs every single forced model,
    on one noise draw of the simulated capture (bench.realdata's scorer); returns default / best forced.

    ``joint_offset_rad``: smooth robot FK errors, as encoder offsets make them: each joint's recorded angle off by
    one N(0, offset) draw, the same at every pose (on top of the per-pose ``joint_noise_rad``)."""
    from bench.realdata import Detections, cross_validate, exocal_fitter
    from exocal.geometry.kinematics import panda

    rng = np.random.default_rng(seed)
    obs = _detect(imgs, board, rng)
    offsets = rng.normal(0, joint_offset_rad, 7) if joint_offset_rad else np.zeros(7)
    q_rec = (
        [q + offsets + rng.normal(0, joint_noise_rad, 7) for q in _POSES_Q]
        if joint_noise_rad
        else [q + offsets for q in _POSES_Q]
    )
    arm = panda()
    offset_label = f", joint offsets {joint_offset_rad} rad, seed {seed}" if joint_offset_rad else ""
    det = Detections(
        f"sim (joint noise {joint_noise_rad} rad{offset_label})",
        "eye_to_hand",
        obs,
        [arm.T_hand_in_world(q) for q in q_rec],
        (1920, 1080),
        None,
        None,
        q_rec,
        arm,  # as `exocal solve` does for a capture of a known robot
    )
    rows = [("default", SolveOptions()), *forced_sim_models()]
    print(f"\n## model selection vs forced models, {det.label}, {len(Th)} poses, 4-fold held-out RMS")
    scores = {}
    for label, opts in rows:
        t0 = time.perf_counter()
        m = cross_validate(det, exocal_fitter(opts), label)
        scores[label] = m.heldout_rms_px
        print(f"  {label:<80s} {m.heldout_rms_px:.4f} px ({(time.perf_counter() - t0) / 5:.2f} s per solve)")
    if scores_out is not None:
        scores_out.update(scores)
    best = min((v, k) for k, v in scores.items() if k != "default")
    out = solve_chain(obs, det.T_hand_in_world, (1920, 1080), SolveOptions(), joint_positions=q_rec, robot=arm)
    pos, rot = se3.pose_error(out.T_cam_in_mount, truth[0])
    print(
        f"  default / best forced ({best[1]}): {scores['default'] / best[0]:.3f}; the default's model on all "
        f"frames: {out.model_label}, camera error {pos:.4f} mm / {rot:.5f} deg"
    )
    return scores["default"] / best[0]


def fresh(n_draws: int, joint_offset_rad: float = 5e-4, joint_noise_rad: float = 3e-5) -> None:
    """The offsets draws (the same seeds, detections and joints) scored on fresh poses, each model fitted on all
    20 frames: default / best forced per draw and over the draws (bench.offsets_summary)."""
    from bench.offsets_fresh import M_POSES, detection_sigma_px, fresh_draw
    from bench.offsets_summary import summary

    imgs, _, truth, board = _clean_renders()
    sigma = detection_sigma_px(_detect(imgs, board, np.random.default_rng(0)), list(_POSES_Q), truth)
    print(f"\n## offsets draws on {M_POSES} fresh poses each (detection noise {sigma:.4f} px per coordinate)")
    rows = [("default", SolveOptions()), *forced_sim_models()]
    draws = []
    for k in range(n_draws):
        rng = np.random.default_rng(100 + k)  # as model_selection_vs_forced draws them
        obs = _detect(imgs, board, rng)
        offsets = rng.normal(0, joint_offset_rad, 7)
        q_rec = [q + offsets + rng.normal(0, joint_noise_rad, 7) for q in _POSES_Q]
        d = fresh_draw(obs, q_rec, offsets, _POSES_Q, truth, board.kind, rows, sigma, seed=100 + k)
        best = min((v, m) for m, v in d.items() if m != "default")
        print(f"  seed {100 + k}: default {d['default']:.4f} px, best forced {best[0]:.4f} px ({best[1]}): "
              f"{d['default'] / best[0]:.3f}")  # fmt: skip
        draws.append(d)
    print("\n".join(summary(draws, np.random.default_rng(0))))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--only", default=None, help="run one part: accuracy | selection | offsets | fresh")
    ap.add_argument("--draws", type=int, default=4, help="offsets: the number of draws (seeds 100, 101, ...)")
    args = ap.parse_args()
    if args.draws < 1:
        ap.error(f"--draws: expected at least 1 draw, got {args.draws}")
    if args.only == "accuracy":
        imgs, Th, truth, board = _clean_renders()
        accuracy_vs_opencv(imgs, Th, truth, board)
        return
    if args.only == "offsets":  # smooth FK errors (not in the full run: ~8 min)
        imgs, Th, truth, board = _clean_renders()
        draws: list[dict[str, float]] = [{} for _ in range(args.draws)]
        ratios = [
            model_selection_vs_forced(imgs, Th, truth, board, 3e-5, seed=100 + k, joint_offset_rad=5e-4, scores_out=d)
            for k, d in enumerate(draws)
        ]
        print(f"\ndefault / best forced over the {len(ratios)} offset draws: " + ", ".join(f"{r:.3f}" for r in ratios))
        from bench.offsets_summary import summary

        print("\n".join(summary(draws, np.random.default_rng(0))))
        return
    if args.only == "fresh":  # the offsets draws scored on 200 fresh poses each (bench/offsets_fresh.py)
        fresh(args.draws)
        return
    if args.only == "selection":
        imgs, Th, truth, board = _clean_renders()
        model_selection_vs_forced(imgs, Th, truth, board)
        model_selection_vs_forced(imgs, Th, truth, board, joint_noise_rad=2e-4)
        return
    imgs, Th, truth, board = _clean_renders()
    accuracy_vs_opencv(imgs, Th, truth, board)
    accuracy_vs_opencv(imgs, Th, truth, board, sigma_dn=6.0, blur=1.0, joint_noise_rad=2e-4)
    accuracy_vs_opencv(imgs, Th, truth, board, sigma_dn=2.0, blur=0.5, joint_noise_rad=2e-4)
    honest_sigma(args.trials)
    honest_sigma(args.trials, joint_noise_rad=2e-4)
    speed()
    print_scale()
    model_selection_vs_forced(imgs, Th, truth, board)
    model_selection_vs_forced(imgs, Th, truth, board, joint_noise_rad=2e-4)


if __name__ == "__main__":
    main()
