"""The work behind `exocal verify` (also used by `exocal solve --holdout`): check, write, print."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from rich.table import Table

from exocal.cli.commands.overlay import write_overlay
from exocal.cli.ui import console, warn
from exocal.files.capture_folder import Capture, read_image
from exocal.handeye import verify
from exocal.report import pictures as report
from exocal.report.verdict import Verdict, verify_verdict
from exocal.schema import CalibrationResult, VerifyResult
from exocal.schema.json_io import save_model
from exocal.vision.detect import BoardObservation


def verify_frames(
    cal: CalibrationResult,
    cap: Capture,
    indices: Sequence[int],
    out: Path,
    obs: Sequence[BoardObservation | None],
    max_rms_px: float | None = None,
    max_err_mm: float | None = None,
    calibration_name: str = "calibration.json",
    written: list[Path] | None = None,
) -> int:
    """Check frames ``indices`` of ``cap``; writes verify.json + pictures in ``out`` (``written``: gets their
    paths); 0 = pass, 1 = fail.

    Thresholds left None come from the calibration (its verify_thresholds), else verify's defaults."""
    names = cap.image_names()
    checked = verify.verify_frames(
        cal,
        [names[i] for i in indices],
        [obs[i] for i in indices],
        [cap.T_hand_in_world[i] for i in indices],
        max_rms_px,
        max_err_mm,
        calibration_name,
        str(cap.folder),
    )
    result = checked.result
    out.mkdir(parents=True, exist_ok=True)
    verdicts = _pictures(cal, cap, list(indices), checked.checks, out, picture_verdict(result))
    save_model(result, out / "verify.json")
    if written is not None:
        written += [out / "verify.json", *(out / name for name in verdicts)]
    _print(result, out)
    for name, v in verdicts.items():
        console.print(f"wrote {out / name}: {v.text}", highlight=False, soft_wrap=True, markup=False)
    return 0 if result.passed else 1


def picture_verdict(result: VerifyResult) -> Verdict:
    """The verdict the verify pictures carry: the worst frame against the thresholds used (in 3D, the frame
    closest to its own limit, which grows with its distance, quoted with that limit)."""
    rms = [f.rms_px for f in result.frames if f.rms_px is not None]
    err = [(f.err_mm, f.max_err_mm or result.max_err_mm) for f in result.frames if f.err_mm is not None]
    worst_err, err_limit = max(err, key=lambda e: e[0] / e[1]) if err else (None, result.max_err_mm)
    return verify_verdict(
        result.passed,
        result.n_frames,
        result.n_failed,
        max(rms) if rms else None,
        worst_err,
        result.max_rms_px,
        err_limit,
    )


def _pictures(
    cal: CalibrationResult,
    cap: Capture,
    indices: list[int],
    checks: list[verify.FrameCheck],
    out: Path,
    verdict: Verdict,
) -> dict[str, Verdict]:
    scored = [(c.frame.rms_px, i, c) for i, c in zip(indices, checks, strict=True) if c.frame.rms_px is not None]
    if not scored:
        warn("no held-out frame shows the board: no pictures written")
        return {}
    scored.sort(key=lambda t: t[0])
    size = tuple(cap.manifest.camera.image_size)
    pics = []
    for label, (_, i, c) in (("worst", scored[-1]), ("typical", scored[len(scored) // 2])):
        img = read_image(cap.image_paths[i], size, cap.size_source)  # type: ignore[arg-type]
        assert c.observed_px is not None and c.predicted_px is not None
        pics.append(
            report.reprojection_image(
                img,
                c.observed_px,
                c.predicted_px,
                f"{label} held-out frame {cap.image_paths[i].name}",
                marker_quads=cap.board.kind != "charuco",
            )
        )
    written = {
        "aruco_reproject_check.png": report.write_png(
            out / "aruco_reproject_check.png", report.side_by_side(pics[0], pics[1]), verdict
        )
    }
    i = scored[-1][1]
    if cap.manifest.frames[i].joint_positions is None:  # a base board's static scene: no robot to draw
        return written
    img = read_image(cap.image_paths[i], size, cap.size_source)  # type: ignore[arg-type]
    v = write_overlay(cap, cal, i, img, out / "mujoco_overlay_check.png", verdict)
    if v is not None:
        written["mujoco_overlay_check.png"] = v
    return written


def _print(result: VerifyResult, out: Path) -> None:
    t = Table(title=f"exocal verify: {'PASS' if result.passed else 'FAIL'}")
    for col in ("frame", "RMS px", "3D err mm", "along ray mm", "across ray mm", "rot deg", "result"):
        t.add_column(col, justify="right" if col != "frame" else "left", no_wrap=col == "frame")  # names whole
    for f in result.frames:
        t.add_row(
            f.image,
            *(
                ("-" if v is None else f"{v:.2f}")
                for v in (f.rms_px, f.err_mm, f.along_ray_mm, f.across_ray_mm, f.rot_err_deg)
            ),
            "ok" if f.passed else f"[red]FAIL[/] {f.reason or ''}",
        )
    console.print(t)
    failed = [f for f in result.frames if not f.passed]
    if failed:  # the table may truncate long names: list the failing frames in full
        console.print(
            "failed frames: " + "; ".join(f"{f.image} ({f.reason or 'failed'})" for f in failed),
            highlight=False,
            markup=False,
            soft_wrap=True,
        )
    summary = "-" if result.rms_px is None else f"{result.rms_px:.3f} px"
    console.print(
        f"held-out frames: {result.n_frames}, failed: {result.n_failed}, overall RMS {summary}, "
        f"thresholds {result.max_rms_px:.2f} px / {result.max_err_mm:.2f} mm ({result.threshold_basis}); "
        f"wrote {out / 'verify.json'}",
        highlight=False,
        markup=False,
    )
