"""`exocal capture`: drive (or follow) the arm and record a frame + measured joints at each pose."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.markup import escape

from exocal import boards
from exocal.cli import ui
from exocal.cli.commands import drive_poses as dp
from exocal.cli.commands import driver_options as do
from exocal.cli.commands import motion_options as mo
from exocal.cli.commands import robot_options as ro
from exocal.cli.option_groups import expand_option_groups
from exocal.errors import ExocalError
from exocal.schema import Mode


def _on_frame(note: Any) -> None:
    from exocal.capture.run import describe_note

    info, warning = describe_note(note)
    ui.console.print(f"captured {info}", highlight=False, markup=False)
    if warning:
        ui.warn(warning)


def _with_ground_truth(out: Path, scene: Any) -> Any:
    """on_frame that also writes the simulator's ground_truth.json (docs/formats.md) once the folder exists."""
    from exocal.schema import json_io as io
    from exocal.sim.capture import ground_truth

    def on_frame(note: Any) -> None:
        if not (out / "ground_truth.json").exists():
            io.save_model(ground_truth(scene), out / "ground_truth.json")
        _on_frame(note)

    return on_frame


def _with_preview(stack: contextlib.ExitStack, cam: Any, spec: Any, port: int) -> Any:
    """The camera wrapped so every captured frame also shows on the preview page served until capture ends."""
    from exocal.cli.commands.preview import intrinsics_for
    from exocal.cli.preview_loop import PublishingCamera
    from exocal.cli.preview_server import PreviewServer, PreviewState
    from exocal.preview.live import PreviewProcessor

    K, dist, known = intrinsics_for(cam, None)
    state = PreviewState(cam.name, spec.name or "board")
    server = stack.enter_context(PreviewServer(state, port))
    ui.console.print(f"[bold]preview[/] of the captured frames at {server.url}", highlight=False)
    return PublishingCamera(cam, PreviewProcessor(spec, K, dist), state, known)


@contextlib.contextmanager
def _says_what_was_kept(out: Path) -> Iterator[None]:
    """On an error or Ctrl-C mid-capture: how many frames the capture folder keeps, and how to go on."""
    try:
        yield
    except (ExocalError, KeyboardInterrupt):
        from exocal.capture.session import MANIFEST
        from exocal.schema import CaptureManifest
        from exocal.schema.json_io import load_model

        if (out / MANIFEST).is_file():
            with contextlib.suppress(ExocalError):
                n = len(load_model(CaptureManifest, out / MANIFEST).frames)
                ui.console.print(
                    f"kept: {n} frame{'' if n == 1 else 's'} in {out / MANIFEST}; the same command with --resume "
                    "captures the rest",
                    highlight=False,
                    markup=False,
                )
        raise


def register(app: typer.Typer) -> None:
    @app.command("capture")
    @ui.error_boundary
    @expand_option_groups
    def capture(
        out: Annotated[
            Path,
            typer.Option("--out", help="Capture folder to write (capture.json + frames/).", rich_help_panel=mo.OUTPUT),
        ],
        camera: Annotated[
            str,
            typer.Option(
                "--camera",
                help="opencv:<index|path|url> | realsense[:serial] | folder:<dir> | sim[:scale]",
                rich_help_panel=mo.CAMERA,
            ),
        ],
        poses: Annotated[
            Path | None, typer.Option("--poses", help="Pose list JSON to drive through.", rich_help_panel=mo.MOTION)
        ] = None,
        manual: Annotated[
            bool,
            typer.Option(
                "--manual",
                help="Move the arm by hand; Enter captures (no command is sent).",
                rich_help_panel=mo.MOTION,
            ),
        ] = False,
        resume: Annotated[
            bool,
            typer.Option("--resume", help="Continue an interrupted capture in --out.", rich_help_panel=mo.OUTPUT),
        ] = False,
        board: Annotated[
            str, typer.Option("--board", help="Board preset name or BoardSpec JSON.", rich_help_panel=mo.CAMERA)
        ] = "even-larger-4x4",
        mode: Annotated[
            str, typer.Option("--mode", help="eye_to_hand | eye_in_hand", rich_help_panel=mo.CAMERA)
        ] = "eye_to_hand",
        motion: mo.MotionOptions = mo.MotionOptions(),
        pose_source: ro.PoseSource = "joints",
        driving: do.DriverOptions = do.DriverOptions(),
        preview_port: Annotated[
            int | None,
            typer.Option("--preview-port", help="Also serve the live preview page (exocal preview) on this port."),
        ] = None,
    ) -> None:
        """Capture a calibration folder: at each settled pose a fresh frame, the measured joints and FK."""
        from exocal.camera import open_camera
        from exocal.camera.folder_camera import FolderCamera
        from exocal.capture import run as capture_run
        from exocal.capture.session import CaptureSession, check_output

        # --- validate everything before anything is opened, moved or written ---------------------
        if mode not in ("eye_to_hand", "eye_in_hand"):
            raise ExocalError(f"--mode: expected eye_to_hand or eye_in_hand, got '{mode}'")
        the_mode: Mode = "eye_to_hand" if mode == "eye_to_hand" else "eye_in_hand"
        spec = boards.load_board(board)
        board_ref = board if board in boards.preset_names() else spec
        folder = camera.strip().startswith("folder:")
        from exocal.camera.factory import check_camera_spec

        check_camera_spec(camera)
        if camera.strip().split(":")[0] == "sim" and not motion.sim:
            raise ExocalError("--camera sim renders the simulated robot: add --sim")
        if manual and poses is not None:
            raise ExocalError("--manual and --poses exclude each other: either drive the poses or move the arm by hand")
        if folder and (poses is not None or manual):
            raise ExocalError("--camera folder:<dir> imports images with their joints.json: drop --poses/--manual")
        if not (manual or folder) and poses is None:
            raise ExocalError("--poses POSES.json is required (or use --manual, or --camera folder:<dir> to import)")
        tf_frames = ro.parse_pose_source(pose_source)
        fjt = driving.trajectory()
        if folder and tf_frames is not None:
            raise ExocalError("--camera folder:<dir> imports recorded joints: drop --pose-source tf:...")
        q_poses = None
        if poses is not None:
            model, q_poses = dp.load_poses(poses, motion.robot, motion.urdf, motion.base_link, motion.hand_link)
        else:
            model = motion.robot_model()
        from exocal.schema.json_io import check_output_folder

        check_output_folder(out, f"--out {out}")  # writable, before the arm moves
        existing = check_output(out, resume)
        if existing is not None:
            from exocal.capture.resume import resumable

            existing = resumable(existing, out, q_poses, str(poses), model.joint_names, ui.warn, motion.settle_tol)
        settings = motion.drive_settings()
        config = motion.link_config(model)

        def make_session(cam: Any) -> CaptureSession:
            hint = cam.intrinsics_hint()
            return CaptureSession(
                out,
                board_ref,
                spec,
                the_mode,
                cam.name,
                cam.image_size,
                model,
                robot_fields={**ro.description_fields(model), **ro.pose_source_fields(tf_frames)},
                intrinsics_K=hint.K if hint else None,
                intrinsics_dist=hint.dist if hint else None,
                existing=existing,
                warn=ui.warn,
            )

        if folder:
            fcam = open_camera(camera)
            assert isinstance(fcam, FolderCamera)
            try:
                fcam.in_model_order(model)  # a pose list's vectors go to the joints its names say
                session = make_session(fcam)
                n = capture_run.import_folder(fcam, session, on_frame=_on_frame)
            finally:
                fcam.close()
            ui.console.print(
                f"[bold]imported[/] {n} frames into {escape(str(out))} ({len(session.manifest.frames)} in total)"
            )
            return

        sim_cam = camera.strip().split(":")[0] == "sim"
        with contextlib.ExitStack() as stack:
            stack.enter_context(_says_what_was_kept(out))  # closed last: after the arm, camera and link
            early = None if sim_cam else open_camera(camera)  # a real camera must work before the arm moves
            if early is not None:
                stack.callback(early.close)
            link, bridge = stack.enter_context(
                dp.open_link(config, motion, model, read_only=manual or fjt, action=driving.action)
            )
            if early is None:
                cam = open_camera(
                    camera,
                    sim_joints=bridge.measured_q,
                    board=spec,
                    mode=the_mode,
                    robot_xml=motion.urdf,
                    hand_body=motion.hand_link,
                )
                stack.callback(cam.close)
            else:
                cam = early
            if preview_port is not None:
                cam = _with_preview(stack, cam, spec, preview_port)
            session = make_session(cam)
            on_frame = _on_frame
            scene = getattr(cam, "scene", None)
            if scene is not None:  # the simulated camera: its ground truth goes beside capture.json
                on_frame = _with_ground_truth(out, scene)
            notify = lambda m: ui.console.print(m, highlight=False)  # noqa: E731
            driver = stack.enter_context(
                do.make_driver(replace(driving, driver=do.GELLO) if manual else driving, link, model, settings, notify)
            )
            driver.wait_first_state()
            hand_pose = None
            if tf_frames is not None:
                hand_pose = stack.enter_context(
                    dp.open_tf(link.config, tf_frames, motion.stale_s, motion.settle_timeout)
                )
            if manual:
                n = capture_run.capture_manual(
                    driver, cam, session, dp.console_prompt, on_frame=on_frame, hand_pose=hand_pose
                )
                status = "done"
            else:
                assert q_poses is not None
                done = session.captured
                todo = [(i, q) for i, q in enumerate(np.asarray(q_poses)) if i not in done]
                if done:
                    ui.console.print(f"resuming: {len(done)} poses already captured, {len(todo)} to go")
                outcome = capture_run.capture_driven(
                    driver,
                    cam,
                    session,
                    todo,
                    motion.auto,
                    None if motion.auto else dp.console_prompt,
                    on_frame=on_frame,
                    on_report=dp.PoseProgress(len(todo), motion.time_scale),
                    hand_pose=hand_pose,
                )
                n, status = len(outcome.reports), outcome.status
        ui.console.print(
            f"[bold]{status}[/]: captured {n} frames this run, "
            f"{len(session.manifest.frames)} in {escape(str(out / 'capture.json'))}",
            highlight=False,
        )
