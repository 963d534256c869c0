"""`exocal verify`: held-out verification of a calibration (a gate for lab scripts)."""

from __future__ import annotations

from pathlib import Path

import typer

from exocal.cli.ui import error_boundary


def register(app: typer.Typer) -> None:
    @app.command("verify")
    @error_boundary
    def verify_cmd(
        calibration: Path = typer.Argument(..., help="calibration.json written by `exocal solve`."),
        held_out: Path = typer.Argument(..., help="Capture folder of frames the solve did not see."),
        out: Path = typer.Option(..., "--out", help="Output folder for verify.json and the check images."),
        max_rms_px: float | None = typer.Option(
            None, "--max-rms-px", help="Per-frame RMS threshold [px] (default: the calibration's own gate, else 2)."
        ),
        max_err_mm: float | None = typer.Option(
            None,
            "--max-err-mm",
            help="Per-frame 3D board position threshold [mm] (default: the calibration's own gate, else 3).",
        ),
        station: Path | None = typer.Option(
            None, "--station", help="Wrist verify: station config giving the base board pose (with --arm)."
        ),
        arm: str | None = typer.Option(None, "--arm", help="Wrist verify: the station arm whose base board is seen."),
    ) -> None:
        """Predict held-out frames through the calibrated chain; exit 0 within thresholds, 1 otherwise."""
        from exocal.baseboard.verify import base_board_calibration
        from exocal.cli.commands.capture_detect import detect_capture
        from exocal.cli.commands.robot_options import manifest_robot
        from exocal.cli.commands.verify_run import verify_frames
        from exocal.files.capture_folder import image_digests, load_capture
        from exocal.handeye.verify import check_compatible, check_held_out
        from exocal.schema import CalibrationResult
        from exocal.schema.json_io import check_output_folder, load_model

        check_output_folder(out, f"--out {out}")
        from exocal.cli.options import check_number

        check_number("--max-rms-px", max_rms_px, unit="px")  # a NaN threshold would pass every frame
        check_number("--max-err-mm", max_err_mm, unit="mm")
        if (station is None) != (arm is None):
            from exocal.errors import ExocalError

            raise ExocalError("--station and --arm go together (wrist verify of the base board)")
        fmt = _format_of(calibration)
        if fmt in ("exocal.pool_pnp/1", "exocal.bimanual/1"):
            if station is not None:
                from exocal.errors import ExocalError

                raise ExocalError(
                    f"--station / --arm: a wrist verify checks an eye_in_hand calibration.json, not the {fmt} "
                    f"result {calibration}; verify that as it is (its own base board), without them"
                )
            code = _verify_base_boards(calibration, fmt, held_out, out, max_rms_px, max_err_mm)
            raise typer.Exit(code)
        cal = load_model(CalibrationResult, calibration)
        if max_rms_px is None or max_err_mm is None:  # its own gate: as wide as its fit
            from exocal.cli.ui import warn
            from exocal.handeye.outliers import POOR_FIT

            for w in (w for w in cal.warnings if w.startswith(POOR_FIT)):
                warn(f"{calibration}: {w}; --max-rms-px / --max-err-mm set a gate of your own")
        if station is not None and arm is not None:
            cal = base_board_calibration(cal, station, arm)
        cap = load_capture(held_out, robot=manifest_robot(held_out))
        m = cap.manifest
        seen = "the calibrated board" if arm is None else f"arm {arm}'s base board (--station)"
        check_compatible(cal, m.camera.image_size, cap.board, m.mode, str(cap.manifest_path), seen)
        # a wrist verify checks another board (the base board), possibly in the fit's images; a calibration written
        # before image digests has none to compare with
        if station is None and any(f.used and f.image_sha256 for f in cal.frames):
            check_held_out(cal, cap.image_names(), image_digests(cap.image_paths), str(cap.manifest_path))
        obs = detect_capture(cap)
        code = verify_frames(
            cal, cap, range(len(cap.image_paths)), out, obs, max_rms_px, max_err_mm, calibration_name=str(calibration)
        )
        raise typer.Exit(code)


def _format_of(path: Path) -> str | None:
    from exocal.schema.json_io import declared_format, load_json

    return declared_format(load_json(path))


def _verify_base_boards(
    path: Path, fmt: str, held_out: Path, out: Path, max_rms_px: float | None, max_err_mm: float | None
) -> int:
    """Scene camera from pool_pnp.json (one arm) or bimanual.json (each arm, in OUT/<arm>/)."""
    from exocal.baseboard.verify import pool_calibration
    from exocal.cli.commands.capture_detect import detect_capture
    from exocal.cli.commands.verify_run import verify_frames
    from exocal.files.capture_folder import image_folder_capture
    from exocal.schema import BimanualResult, PoolPnpResult
    from exocal.schema.json_io import load_model

    if fmt == "exocal.pool_pnp/1":
        pools = {"": load_model(PoolPnpResult, path)}
    else:
        pools = {f"{name}": p for name, p in load_model(BimanualResult, path).arms.items()}
    cals = {arm: pool_calibration(p, str(path)) for arm, p in pools.items()}
    caps = {arm: image_folder_capture(held_out, cal) for arm, cal in cals.items()}
    # every image is read (and its size checked) before anything is written
    obs = {arm: detect_capture(cap) for arm, cap in caps.items()}
    code = 0
    for arm, cal in cals.items():
        cap = caps[arm]
        where = out / arm if arm else out
        code = max(
            code,
            verify_frames(cal, cap, range(len(cap.image_paths)), where, obs[arm], max_rms_px, max_err_mm, str(path)),
        )
    return code
