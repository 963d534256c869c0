"""`exocal import FORMAT SOURCE --out CAPTURE_DIR`: other tools' data as an exocal capture folder."""

from __future__ import annotations

import itertools
from pathlib import Path

import typer

from exocal.cli.ui import console, error_boundary, progress, warn

FORMAT_HELP = "industrial-calibration (a cal_data.yaml or its folder) | poses-folder (images + one pose file each)"


def register(app: typer.Typer) -> None:
    @app.command("import")
    @error_boundary
    def import_data(
        fmt: str = typer.Argument(..., metavar="FORMAT", help=FORMAT_HELP),
        source: Path = typer.Argument(..., help="cal_data.yaml (or its folder), or the folder of images."),
        out: Path = typer.Option(..., "--out", help="New capture folder to write (must not exist or be empty)."),
        link: bool = typer.Option(False, "--link", help="Symlink the images instead of copying them."),
        mode: str | None = typer.Option(None, "--mode", help="[poses-folder] eye_to_hand | eye_in_hand."),
        board: str | None = typer.Option(
            None, "--board", help="Board preset or BoardSpec JSON ([poses-folder] required; overrides the finder)."
        ),
        intrinsics: Path | None = typer.Option(
            None, "--intrinsics", help="CameraIntrinsics JSON: K and dist (overrides the source's intrinsics)."
        ),
        poses: Path | None = typer.Option(
            None, "--poses", help="[poses-folder] Folder of the pose files (default: SOURCE)."
        ),
        pose_format: str = typer.Option(
            "auto", "--pose-format", help="[poses-folder] auto | matrix | xyz-quat | joints."
        ),
        quat_order: str | None = typer.Option(
            None, "--quat-order", help="[poses-folder] xyzw | wxyz: order of quaternions given as 4 bare numbers."
        ),
        robot: str | None = typer.Option(
            None, "--robot", help="[poses-folder] Robot model for joint positions (panda, fr3)."
        ),
        position_units: str = typer.Option(
            "m", "--position-units", help="[poses-folder] m | mm: units of the positions."
        ),
    ) -> None:
        """Convert FORMAT data at SOURCE into a capture folder (capture.json + frames/) for `exocal solve`."""
        from exocal import boards
        from exocal.errors import ExocalError
        from exocal.files import importers
        from exocal.files.importers.staging import check_out
        from exocal.schema import CameraIntrinsics
        from exocal.schema.json_io import check_output_folder, load_model

        if fmt not in importers.FORMATS:
            raise ExocalError(f"unknown import format '{fmt}': expected one of {', '.join(importers.FORMATS)}")
        check_out(out)  # before any reading: nothing is overwritten, and the folder can be written
        check_output_folder(out, f"--out {out}")
        if position_units not in ("m", "mm"):
            raise ExocalError(f"--position-units '{position_units}': expected m or mm")
        intr = load_model(CameraIntrinsics, intrinsics) if intrinsics is not None else None
        spec = boards.load_board(board) if board is not None else None
        if fmt == "industrial-calibration":
            flags = (("--mode", mode), ("--poses", poses), ("--quat-order", quat_order), ("--robot", robot))
            given = [f for f, v in flags if v]
            if given or pose_format != "auto" or position_units != "m":
                raise ExocalError(
                    f"{', '.join(given) or '--pose-format/--position-units'}: not used by industrial-calibration "
                    "(its cal_data.yaml says the mode, and its poses are x y z + quaternion in metres)"
                )
        elif mode is None or board is None or spec is None:
            raise ExocalError("poses-folder needs --mode (eye_to_hand | eye_in_hand) and --board (preset or JSON)")
        bar = progress(itertools.count(), "linking images" if link else "copying images")

        def step(_i: int) -> None:
            next(bar, None)

        try:
            if fmt == "industrial-calibration":
                result = importers.import_industrial_calibration(source, out, link, spec, intr, step)
            else:
                assert mode is not None and board is not None and spec is not None  # checked above
                opts = importers.PosesFolderOptions(
                    mode=mode,
                    board=board if (boards.BOARDS_DIR / f"{board}.json").is_file() else spec,
                    intrinsics=intr,
                    poses_dir=poses,
                    pose_format=pose_format,
                    quat_order=quat_order,
                    robot=robot,
                    position_scale=0.001 if position_units == "mm" else 1.0,
                    ignore=tuple(p for p in (intrinsics, Path(board)) if p is not None),
                )
                result = importers.import_poses_folder(source, out, opts, link, step)
        finally:
            bar.close()
        for w in result.warnings:
            warn(w)
        m = result.manifest
        board_name = m.board if isinstance(m.board, str) else (m.board.name or "inline BoardSpec")
        k = "given" if m.camera.K is not None else "none (solve estimates it)"
        dist = "given" if m.camera.dist is not None else "none"
        console.print(
            f"wrote {out / 'capture.json'}: {result.n_frames} frames ({'linked' if link else 'copied'}), "
            f"mode {m.mode}, board {board_name}, {m.camera.image_size[0]}x{m.camera.image_size[1]}, "
            f"K {k}, dist {dist}",
            highlight=False,
            markup=False,
            soft_wrap=True,
        )
