"""`exocal solve`: joint hand-eye calibration of a capture folder (or a simulated one)."""

from __future__ import annotations

import contextlib
from pathlib import Path

import typer

from exocal.cli.ui import error_boundary


def parse_frames(text: str | None) -> list[int] | None:
    """'0-9,12,15' -> [0..9, 12, 15]."""
    from exocal.errors import ExocalError

    if text is None:
        return None
    out: list[int] = []
    try:
        for part in text.split(","):
            a, _, b = part.strip().partition("-")
            if b and int(b) < int(a):
                raise ExocalError(f"--use-frames '{text}': the range '{part.strip()}' is empty (expected low-high)")
            out.extend(range(int(a), int(b) + 1) if b else [int(a)])
    except ValueError:
        raise ExocalError(f"--use-frames '{text}': expected frame numbers and ranges like '0-9,12'") from None
    return out


def register(app: typer.Typer) -> None:
    @app.command("solve")
    @error_boundary
    def solve(
        capture: Path | None = typer.Argument(None, help="Capture folder (capture.json + frames/). Omit with --sim."),
        out: Path = typer.Option(..., "--out", help="Output folder for calibration.json and the check images."),
        sim: bool = typer.Option(False, "--sim", help="Render a capture of the simulated Panda first, then solve it."),
        poses: Path | None = typer.Option(None, "--poses", help="[--sim] PoseList JSON (default: the example list)."),
        seed: int = typer.Option(0, "--seed", help="[--sim] Seed of the sensor noise."),
        board: str | None = typer.Option(
            None,
            "--board",
            help="[--sim] Hand board preset or BoardSpec JSON (grid or ChArUco; default even-larger-4x4).",
        ),
        noise_px: float = typer.Option(0.0, "--noise-px", help="[--sim] Extra Gaussian corner noise [px]."),
        sensor_noise_dn: float = typer.Option(2.0, "--sensor-noise", help="[--sim] Image noise sigma [DN]."),
        fix_intrinsics: bool | None = typer.Option(
            None,
            "--fix-intrinsics/--refine-intrinsics",
            help="Keep capture K fixed / refine it (default: chosen by held-out prediction).",
        ),
        dist_model: str | None = typer.Option(
            None, "--dist-model", help="none | k1 | k1k2 | k1k2p1p2 | full (default: chosen by held-out prediction)"
        ),
        board_scale: float | None = typer.Option(None, "--board-scale", help="Measured print scale (fixes it)."),
        assume_exact_board: bool = typer.Option(False, "--assume-exact-board", help="Do not estimate the scale."),
        estimate_board_scale: bool = typer.Option(
            False, "--estimate-board-scale", help="Always estimate the print scale (default: chosen)."
        ),
        use_frames: str | None = typer.Option(None, "--use-frames", help="Only these frames, e.g. '0-9,12'."),
        holdout: float = typer.Option(0, "--holdout", help="Keep N frames (or a fraction < 1) out; verify on them."),
        min_corners: int = typer.Option(8, "--min-corners", help="Frames with fewer corners are rejected."),
        corner_refine: str = typer.Option("edge", "--corner-refine", help="edge (edge fits, default) | subpix"),
        fk_errors: bool | None = typer.Option(
            None,
            "--fk-errors/--rigid-robot",
            help="Model per-pose robot FK errors / trust the FK exactly (default: chosen by held-out prediction, "
            "or a blend of the two fits when it predicts better).",
        ),
        fk_prior: str | None = typer.Option(
            None,
            "--fk-prior",
            help="The FK-error model's prior: joints (needs recorded joints of a known robot) | hand-pose (default: "
            "both scored by held-out prediction when the joints are known, else hand-pose).",
        ),
        force: bool = typer.Option(
            False, "--force", help="Write an unusable solve (or one with shifted image pairing) anyway."
        ),
        workers: int = typer.Option(
            0,
            "--workers",
            help="Detection workers over the frames (0: one per core, up to 8: threads on <= 2 cores, processes "
            "beyond; 1: none; n > 1: n processes).",
        ),
    ) -> None:
        """Solve camera and board poses (and intrinsics) from a capture folder."""
        from exocal.errors import ExocalError

        if (capture is None) == (not sim):
            raise ExocalError("give either a CAPTURE_DIR or --sim (not both, not neither)")
        if board is not None and not sim:
            raise ExocalError("--board is for --sim; a capture folder names its board in capture.json")
        if workers < 0:
            raise ExocalError(f"--workers: expected 0 (one per core) or a number of processes >= 1, got {workers}")
        if not sim:  # the pool's server imports the detector and the frame reader while this process goes on
            from exocal.vision.pool import prestart_workers

            prestart_workers(workers, ["exocal.files.capture_folder"])
        from exocal.schema.json_io import check_output_folder

        check_output_folder(out, f"--out {out}")  # before any work: a solve must not end in an unwritable folder
        if capture is not None and out.resolve() == capture.resolve():
            raise ExocalError(
                f"--out {out} is the capture folder: expected a folder of its own for calibration.json and the "
                f"pictures (e.g. --out {capture.parent / (capture.name + '_solve')})"
            )
        from exocal.cli.options import check_number

        check_number("--holdout", holdout, strict=False, unit="frames (or a fraction < 1)")
        check_number("--noise-px", noise_px, strict=False, unit="px")
        check_number("--sensor-noise", sensor_noise_dn, strict=False, unit="DN")
        check_number("--board-scale", board_scale)
        if min_corners < 4:
            raise ExocalError(f"--min-corners: expected at least 4 corners (a board pose needs 4), got {min_corners}")
        from exocal.vision.intrinsics import dist_model_flags

        if dist_model is not None:
            dist_model_flags(dist_model)  # refuse an unknown --dist-model up front (also when intrinsics are fixed)
        if fk_prior is not None and fk_prior not in ("joints", "hand-pose"):
            raise ExocalError(f"--fk-prior: expected joints or hand-pose, got {fk_prior!r}")
        if fk_prior is not None and fk_errors is False:
            raise ExocalError("--fk-prior is the FK-error model's prior: it cannot go with --rigid-robot")
        frames = parse_frames(use_frames)
        with contextlib.ExitStack() as stack:
            sim_scene = None
            if sim:
                from exocal.cli.commands.solve_sim import simulate_capture

                # the scene stays open for the overlay picture (closed last, also on errors)
                capture, sim_scene = simulate_capture(out / "sim_capture", poses, seed, sensor_noise_dn, board)
                stack.callback(sim_scene.close)
            if capture is None:  # unreachable: checked above; keeps the type checker informed
                raise ExocalError("no capture folder")
            from exocal.cli.commands.solve_start import start_solve

            # the detection workers start first; the solver's modules are imported while they detect
            started = stack.enter_context(start_solve(capture, corner_refine, workers))
            from exocal.cli.commands.solve_run import solve_started
            from exocal.handeye.pipeline import SolveOptions

            options = SolveOptions(
                fix_intrinsics=fix_intrinsics,
                dist_model=dist_model,
                board_scale=board_scale,
                assume_exact_board=assume_exact_board,
                min_corners=min_corners,
                use_frames=frames,
                model_fk_errors=fk_errors,
                fk_prior=None if fk_prior is None else fk_prior.replace("-", "_"),
                estimate_board_scale=estimate_board_scale,
                force=force,
            )
            code = solve_started(
                started, out, options, noise_px=noise_px, seed=seed, holdout=holdout, sim_gate=sim, sim_scene=sim_scene
            )
        raise typer.Exit(code)
