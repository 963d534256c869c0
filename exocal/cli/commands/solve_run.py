"""The work behind `exocal solve`: load, detect (with progress), solve, write, report."""

from __future__ import annotations

import dataclasses
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rich.markup import escape
from rich.table import Table

from exocal import boards
from exocal.cli.background import Background
from exocal.cli.commands.overlay import write_overlay
from exocal.cli.commands.solve_start import StartedSolve, start_solve
from exocal.cli.commands.stale_outputs import remove_stale, say_removed
from exocal.cli.commands.verify_run import verify_frames
from exocal.cli.ui import cli_text, console, warn
from exocal.errors import SolveError
from exocal.files.capture_folder import Capture, image_digests, read_image
from exocal.geometry import kinematics
from exocal.handeye import result as calibration
from exocal.handeye.frames import (
    EXCLUDED,
    HELD_OUT,
    SAME_IMAGE,
    fit_frames,
    holdout_indices,
    not_rejected,
    without_duplicates,
)
from exocal.handeye.pipeline import MIN_POSES, SolveOptions, SolveOutcome, solve_chain
from exocal.report import pictures as report
from exocal.report.summary import summary_image
from exocal.report.verdict import SIM_GATE_DEG, SIM_GATE_MM, Verdict, solve_verdict
from exocal.schema import CalibrationResult
from exocal.schema.json_io import save_model
from exocal.vision.batch import with_corner_noise
from exocal.vision.detect import BoardObservation

if TYPE_CHECKING:  # mujoco is imported only for --sim
    from exocal.sim.scene import RobotScene


def robot_model(cap: Capture) -> kinematics.DHArm | None:
    """The built-in model named by capture.json's robot.model, or None (no joint-space FK prior then)."""
    if cap.manifest.robot is None or cap.manifest.robot.model not in kinematics.ROBOT_MODELS:
        return None
    return kinematics.get_robot_model(cap.manifest.robot.model)


def run_solve(
    capture_dir: Path,
    out: Path,
    options: SolveOptions,
    noise_px: float = 0.0,
    seed: int = 0,
    holdout: float = 0,
    sim_gate: bool = False,
    corner_refine: str = "edge",
    workers: int = 0,
) -> int:
    """Solve a capture folder into ``out``; exit code (1: held-out verify failed, or with ``sim_gate``
    the error against the simulator's truth exceeds SIM_GATE_MM / SIM_GATE_DEG)."""
    with start_solve(capture_dir, corner_refine, workers) as started:
        return solve_started(started, out, options, noise_px, seed, holdout, sim_gate)


def solve_started(
    started: StartedSolve,
    out: Path,
    options: SolveOptions,
    noise_px: float = 0.0,
    seed: int = 0,
    holdout: float = 0,
    sim_gate: bool = False,
    sim_scene: RobotScene | None = None,
) -> int:
    """:func:`run_solve` of a capture whose detection :func:`start_solve` started; ``sim_scene``: the open
    scene a simulated capture was rendered with (the overlay picture draws with it)."""
    cap, described = started.cap, started.described
    cam = cap.manifest.camera
    n = len(cap.image_paths)
    if n < MIN_POSES:
        raise SolveError(
            f"{cap.manifest_path}: the capture has {n} frame{'s' if n != 1 else ''}; the hand-eye fit needs "
            f"at least {MIN_POSES} robot poses with the board in view"
        )
    held = holdout_indices(n, holdout)
    # the image digests calibration.json records (verify refuses frames the fit saw): read on a daemon thread while
    # the frames are detected (a solve that fails does not wait for it), done before the solve, whose model selection
    # forks only while no other thread runs (exocal.estimation.fork_pool)
    digests = Background(image_digests, list(cap.image_paths))
    options = dataclasses.replace(
        options,
        mode=cap.manifest.mode,
        K_hint=None if cam.K is None else np.asarray(cam.K),
        dist_hint=None if cam.dist is None else np.asarray(cam.dist),
        use_frames=fit_frames(n, options.use_frames, held),
    )
    obs = with_corner_noise(started.observations(), noise_px, np.random.default_rng(seed + 7919))
    image_sha256 = digests.result()
    names = cap.image_names()
    held, dropped = without_duplicates(image_sha256, options.use_frames or [], held)
    if dropped:  # the same image twice: fitted once, and never verified on when it was fitted
        options = dataclasses.replace(options, use_frames=[i for i in options.use_frames or [] if i not in dropped])
        for i, (j, what) in dropped.items():
            warn(f"{names[i]} is the same image as {names[j]} (SHA-256): left out of the {what}")
        if holdout and not held:
            warn("every held-out frame is a copy of another frame: nothing is left to verify on (--holdout)")
    joints = [None if f.joint_positions is None else np.asarray(f.joint_positions) for f in cap.manifest.frames]
    outcome = solve_chain(
        obs,
        cap.T_hand_in_world,
        (int(cam.image_size[0]), int(cam.image_size[1])),
        options,
        joints,
        described if described is not None else robot_model(cap),  # type: ignore[arg-type]
    )
    for i in held:
        outcome.frames[i].reject_reason = HELD_OUT
    for i, (j, _) in dropped.items():
        outcome.frames[i].reject_reason = f"{SAME_IMAGE} {names[j]}"
    stamps = [f.stamp for f in cap.manifest.frames if f.stamp]
    result = calibration.build_result(
        outcome,
        cap.board,
        cap.image_names(),
        (int(cam.image_size[0]), int(cam.image_size[1])),
        stamps[0] if stamps else None,
        cap.ground_truth,
        image_sha256,
    )
    verify_code = 0
    out.mkdir(parents=True, exist_ok=True)
    verdicts = _write_pictures(cap, outcome, result, obs, out, sim_scene)
    save_model(result, out / "calibration.json")
    written = [out / "calibration.json", *(out / name for name in verdicts)]
    notes = {out / name: v.text for name, v in verdicts.items()}
    _print(result, outcome, written, notes, forced_rigid=options.model_fk_errors is False)
    held_written: list[Path] = []
    if held:  # after the solve's own table: the verify of its held-out frames, with its table and files
        verify_code = verify_frames(result, cap, held, out / "holdout", obs, written=held_written)
    # the folder holds this solve's outputs only (not a picture it skipped, nor holdout/ without --holdout)
    stale = [out / n for n in SOLVE_FILES] + [out / "holdout" / n for n in HOLDOUT_FILES]
    say_removed(remove_stale(stale, written + held_written))
    return max(verify_code, _sim_gate(result) if sim_gate else 0)


#: The files a solve may write in its --out folder and in its holdout/ subfolder (`--holdout`).
SOLVE_FILES = ("calibration.json", "aruco_reproject_check.png", "calibrate_output.png", "mujoco_overlay_check.png")
HOLDOUT_FILES = ("verify.json", "aruco_reproject_check.png", "mujoco_overlay_check.png")


def _sim_gate(result: CalibrationResult) -> int:
    pos, rot, _ = calibration.sim_errors(result)
    if pos is None or rot is None:
        return 0
    if pos > SIM_GATE_MM or rot > SIM_GATE_DEG:
        warn(
            f"sim check failed: camera pose error {pos:.3f} mm / {rot:.4f} deg "
            f"exceeds {SIM_GATE_MM} mm / {SIM_GATE_DEG} deg"
        )
        return 1
    return 0


def _n_rejected(result: CalibrationResult) -> int:
    """Frames the solve rejected (held-out frames, those left out by --use-frames and copies are not rejections)."""
    return sum(not f.used and not not_rejected(f.reject_reason) for f in result.frames)


def picture_verdict(result: CalibrationResult) -> Verdict:
    """The verdict every picture of this solve carries."""
    return solve_verdict(  # the pictures show corners through the rigid chain: graded by that RMS
        result.rms_reprojection_px if result.rms_chain_px is None else result.rms_chain_px,
        result.n_poses_used,
        _n_rejected(result),
        result.warnings,
        (result.T_cam_world_pos_err_mm, result.T_cam_world_rot_err_deg),
    )


def _write_pictures(
    cap: Capture,
    outcome: SolveOutcome,
    result: CalibrationResult,
    obs: list[BoardObservation | None],
    out: Path,
    sim_scene: RobotScene | None = None,
) -> dict[str, Verdict]:
    """aruco_reproject_check.png, calibrate_output.png, mujoco_overlay_check.png; their verdicts by file name.

    Each PNG is encoded and written on a thread while the next picture is drawn (exocal.report.png_write:
    its numpy row filter leaves Python free, ISA-L's deflate holds the GIL for ~20 ms of a 1600x1356
    picture, a third of cv2.imwrite's time); all are on disk when this returns (a failed write raises here).
    """
    with ThreadPoolExecutor(2, thread_name_prefix="exocal-png") as writer:
        pending = _draw_pictures(cap, outcome, result, obs, out, writer, sim_scene)
        return {name: v if isinstance(v, Verdict) else v.result() for name, v in pending.items()}


def _draw_pictures(
    cap: Capture,
    outcome: SolveOutcome,
    result: CalibrationResult,
    obs: list[BoardObservation | None],
    out: Path,
    writer: ThreadPoolExecutor,
    sim_scene: RobotScene | None = None,
) -> dict[str, Verdict | Future[Verdict]]:
    verdict = picture_verdict(result)
    written: dict[str, Verdict | Future[Verdict]] = {}
    size = tuple(cap.manifest.camera.image_size)
    # the used frame with the median residual: a typical frame
    used = sorted(outcome.used, key=lambda i: outcome.frames[i].rms_px or 0.0)
    k = used[len(used) // 2]
    o = obs[k]
    img = read_image(cap.image_paths[k], size)  # type: ignore[arg-type]
    if o is not None:
        pred = calibration.predict_pixels(result, cap.T_hand_in_world[k], o.object_points_m)
        T_board_in_cam = calibration.T_board_in_cam(result, cap.T_hand_in_world[k])
        pic = report.reprojection_image(
            img,
            o.image_points_px,
            pred,
            f"{cap.image_paths[k].name}: corners through the solved chain",
            T_board_in_cam,
            outcome.K,
            outcome.dist,
            axis_length_m=0.5 * boards.extent_m(cap.board)[0],
            marker_quads=cap.board.kind != "charuco",
        )
        written["aruco_reproject_check.png"] = writer.submit(
            report.write_png, out / "aruco_reproject_check.png", pic, verdict
        )
    else:
        pic = img
    T_board_in_mount = outcome.T_board_in_mount
    e2h = outcome.mode == "eye_to_hand"
    boards_world = [(cap.T_hand_in_world[i] @ T_board_in_mount) if e2h else T_board_in_mount for i in outcome.used]
    pose_name = "T_cam_in_world (camera in the robot base)" if e2h else "T_cam_in_hand (camera in the flange)"
    summary = summary_image(
        pic,
        cap.image_names(),
        [f.rms_px for f in outcome.frames],
        [f.used for f in outcome.frames],
        None,
        outcome.T_cam_in_mount if e2h else None,
        np.array([T[:3, 3] for T in boards_world]).reshape(-1, 3),
        outcome.T_cam_in_mount,
        pose_name,
        [f"{len(outcome.used)} poses, chain RMS {outcome.chain_rms_px:.3f} px", f"mode {outcome.mode}"],
    )
    written["calibrate_output.png"] = writer.submit(report.write_png, out / "calibrate_output.png", summary, verdict)
    v = write_overlay(cap, result, k, img, out / "mujoco_overlay_check.png", verdict, sim_scene)
    if v is not None:
        written["mujoco_overlay_check.png"] = v
    return written


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _print(
    result: CalibrationResult,
    outcome: SolveOutcome,
    written: list[Path],
    notes: dict[Path, str] | None = None,
    forced_rigid: bool = False,
) -> None:
    t = Table(title="exocal solve", show_header=True)
    t.add_column("quantity")
    t.add_column("value", justify="right")
    n_rej = _n_rejected(result)
    n_held = sum(f.reject_reason == HELD_OUT for f in result.frames)
    n_left = sum(f.reject_reason == EXCLUDED for f in result.frames)
    n_same = sum((f.reject_reason or "").startswith(SAME_IMAGE) for f in result.frames)
    asides = ((n_held, f"{n_held} held out"), (n_left, f"{n_left} not in --use-frames"), (n_same, f"{n_same} copies"))
    aside = ", ".join(t for n, t in asides if n)
    t.add_row("poses used / rejected", f"{result.n_poses_used} / {n_rej}" + (f" ({aside})" if aside else ""))
    chain = result.rms_chain_px
    if chain is None or abs(chain - result.rms_reprojection_px) < 5e-4:
        t.add_row("RMS reprojection", f"{result.rms_reprojection_px:.3f} px")
    else:  # the FK-error model: its own residual, and the rigid chain's prediction with the same solution
        blend = result.model_selection.blend if result.model_selection is not None else None
        what = "per-pose FK errors" if blend is None else f"FK errors at weight {blend.fk_errors_weight:.2f}"
        t.add_row(f"RMS reprojection (with {what})", f"{result.rms_reprojection_px:.3f} px")
        t.add_row("RMS through the rigid chain (robot FK as measured)", f"{chain:.3f} px")
    for name, s in result.uncertainty.items():
        t.add_row(f"{name} 1-sigma", f"{s.pos_mm:.3f} mm / {s.rot_deg:.4f} deg")
    t.add_row("fx, fy", f"{result.K[0][0]:.2f}, {result.K[1][1]:.2f} px")
    if result.robot_fk_sigma_mm is not None and result.robot_fk_sigma_deg is not None:
        t.add_row(
            "robot FK error per pose (est.)", f"{result.robot_fk_sigma_mm:.3f} mm / {result.robot_fk_sigma_deg:.4f} deg"
        )
        if result.robot_fk_sigma_joint_rad is not None:
            t.add_row("  as joint error (est.)", f"{np.degrees(result.robot_fk_sigma_joint_rad):.4f} deg per joint")
    elif forced_rigid:  # no test decided it: the F statistic alone would read as a verdict
        t.add_row("robot FK errors", "not modelled (--rigid-robot): rigid chain")
    elif outcome.fk_test_F is not None and result.model_selection is None:
        t.add_row("robot FK errors", f"not significant (F = {outcome.fk_test_F:.2f}): rigid chain")
    if result.verify_thresholds is not None:
        v = result.verify_thresholds
        t.add_row("verify gate (default)", f"{v.max_rms_px:.2f} px / {v.max_err_mm:.2f} mm")
        if v.reference_distance_m is not None:  # the limit verify quotes for a farther frame is larger
            t.add_row("  3D limit grows beyond", f"{v.reference_distance_m:.2f} m (with the distance)")
    if result.board_scale_sigma is not None:
        t.add_row("board scale", f"{result.board_scale * 100:.2f} % +/- {result.board_scale_sigma * 100:.2f} %")
    cam_pos, cam_rot, board_pos = calibration.sim_errors(result)
    if cam_pos is not None:
        t.add_row("\\[sim] camera error vs truth", f"{cam_pos:.3f} mm / {_fmt(cam_rot, '.4f')} deg")
        board_in = "hand" if result.mode == "eye_to_hand" else "world"
        t.add_row(f"\\[sim] board-in-{board_in} error", f"{_fmt(board_pos, '.3f')} mm")
        t.add_row("\\[sim] fx error", f"{_fmt(result.fx_err_pct, '.4f')} %")
    console.print(t)
    if result.model_selection is not None:
        console.print(f"model: {escape(result.model_selection.summary)}", highlight=False)
    for f in result.frames:
        if not f.used:
            console.print(f"  frame {escape(f.image)}: {escape(cli_text(f.reject_reason or ''))}", highlight=False)
    for w in result.warnings:
        warn(w)
    from exocal.cli.pose_text import intrinsics_line, print_transforms
    from exocal.files.result_frames import result_transforms

    print_transforms(
        result_transforms(result), written, notes, intrinsics_line(result.K, result.dist, "calibration.json")
    )
