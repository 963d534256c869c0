"""`exocal preview`: a live page (localhost) with the camera frame, detections, numbers and pose coverage."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated, Any

import typer

from exocal.cli import ui
from exocal.cli.options import check_number

EXAMPLE_POSES = Path(__file__).resolve().parents[3] / "examples" / "panda_calib_poses.json"

Port = Annotated[int, typer.Option("--port", help="Port of the page (0: any free port).")]
Bind = Annotated[
    str, typer.Option("--bind", help="Address to listen on; 127.0.0.1 keeps it local (reach it over ssh -L).")
]


def intrinsics_for(camera: Any, path: Path | None) -> tuple[Any, Any, bool]:
    """(K (3, 3), dist, known): ``--intrinsics`` file, else the camera's own, else a guess from the image size."""
    import numpy as np

    from exocal.camera.sources import load_intrinsics
    from exocal.preview.stats import guess_K

    intr = load_intrinsics(path) if path is not None else camera.intrinsics_hint()
    if intr is None:
        return guess_K(camera.image_size), np.zeros(5), False
    return np.asarray(intr.K, dtype=np.float64), np.asarray(intr.dist, dtype=np.float64), True


def register(app: typer.Typer) -> None:
    @app.command("preview")
    @ui.error_boundary
    def preview(
        source: Annotated[
            str,
            typer.Argument(help="Camera: opencv:<index|path|url> | realsense[:serial] | folder:<dir> | sim[:scale]"),
        ],
        board: Annotated[str, typer.Option("--board", help="Board preset name or BoardSpec JSON.")] = "even-larger-4x4",
        port: Port = 8765,
        bind: Bind = "127.0.0.1",
        intrinsics: Annotated[
            Path | None, typer.Option("--intrinsics", help="CameraIntrinsics JSON (or capture.json with camera.K).")
        ] = None,
        poses: Annotated[
            Path | None, typer.Option("--poses", help="sim only: pose list the simulated arm cycles through.")
        ] = None,
        max_seconds: Annotated[
            float | None, typer.Option("--max-seconds", help="Stop after this long [s] (default: until Ctrl-C).")
        ] = None,
        frames: Annotated[int | None, typer.Option("--frames", help="Stop after this many frames.")] = None,
        fps: Annotated[float, typer.Option("--fps", help="Most frames per second to process.")] = 10.0,
    ) -> None:
        """Serve a live preview page: the frame with detected markers, marker size, distance, residual, coverage."""
        import numpy as np

        from exocal import boards
        from exocal.camera.factory import check_camera_spec, open_camera
        from exocal.cli.preview_loop import run_loop
        from exocal.cli.preview_server import PreviewServer, PreviewState
        from exocal.errors import ExocalError
        from exocal.preview.live import PreviewProcessor

        check_camera_spec(source)
        check_number("--max-seconds", max_seconds)
        check_number("--fps", fps)
        if frames is not None and frames < 1:
            raise ExocalError(f"--frames: expected a count >= 1, got {frames}")
        if not 0 <= port <= 65535:
            raise ExocalError(f"--port: expected 0..65535, got {port}")
        spec = boards.load_board(board)
        kind = source.strip().partition(":")[0]
        if poses is not None and kind != "sim":
            raise ExocalError("--poses drives the simulated arm: use it with SOURCE sim[:scale]")
        with contextlib.ExitStack() as stack:
            if kind == "sim":
                from exocal.cli.commands.drive_poses import load_poses

                _, q_poses = load_poses(poses or EXAMPLE_POSES, None)
                state_q = {"i": 0}

                def joints() -> Any:
                    q = np.asarray(q_poses[state_q["i"] % len(q_poses)])
                    state_q["i"] += 1
                    return q

                cam: Any = open_camera(source, sim_joints=joints, board=spec)
            elif kind == "folder":  # each image once; a preview looks at frames, not at their joints
                from exocal.camera.folder_camera import FolderCamera

                cam = FolderCamera(source.strip().partition(":")[2], joints=False)
            else:
                cam = open_camera(source)
            stack.callback(cam.close)
            grab = cam.grab
            K, dist, known = intrinsics_for(cam, intrinsics)
            if not known:
                ui.warn("no intrinsics (pass --intrinsics): distance and residual use a guessed focal length")
            state = PreviewState(cam.name, spec.name or board)
            server = stack.enter_context(PreviewServer(state, port, bind))
            ui.console.print(f"[bold]preview[/] of {cam.name} at {server.url}  (Ctrl-C stops)", highlight=False)
            if bind in ("127.0.0.1", "localhost"):
                ui.console.print(f"from another machine: ssh -L {server.port}:localhost:{server.port} <this host>")
            processor = PreviewProcessor(spec, K, dist)
            try:
                result = run_loop(grab, processor, state, known, frames, max_seconds, min_period_s=1.0 / fps)
            except KeyboardInterrupt:
                ui.console.print("stopped")
                return
        last = result.last
        summary = last.coverage.summary().as_dict() if last is not None else {}
        ui.console.print(
            f"[bold]done[/]: {result.frames} frames in {result.seconds:.1f} s; "
            f"coverage {summary.get('image_cells', 0)}/{summary.get('image_cells_total', 0)} image cells, "
            f"{summary.get('tilt_bins', 0)} tilt bins",
            highlight=False,
        )
