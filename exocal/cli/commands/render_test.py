"""`exocal render-test`: render the Panda + hand board from the default camera and check detection."""

from __future__ import annotations

from pathlib import Path

import typer

from exocal.cli.ui import console, error_boundary

EXAMPLE_POSES = Path(__file__).resolve().parents[3] / "examples" / "panda_calib_poses.json"


def parse_joints(text: str) -> list[float]:
    """'q1,q2,...' [rad] -> floats; one-line error naming the bad item."""
    from exocal.errors import ExocalError

    items = [t.strip() for t in text.split(",") if t.strip()]
    try:
        return [float(t) for t in items]
    except ValueError:
        bad = next(t for t in items if not _is_float(t))
        raise ExocalError(f"--joints: '{bad}' is not a number; expected comma-separated radians q1,...,q7") from None


def _is_float(t: str) -> bool:
    try:
        float(t)
    except ValueError:
        return False
    return True


def register(app: typer.Typer) -> None:
    @app.command("render-test")
    @error_boundary
    def render_test(
        joints: str | None = typer.Option(None, "--joints", help="Joint positions q1,...,q7 in radians."),
        pose_index: int | None = typer.Option(None, "--pose-index", help="Index into the pose list (default 0)."),
        poses: Path | None = typer.Option(
            None, "--poses", help="Pose list (exocal.poses/1) for --pose-index; also predicts its calibration quality."
        ),
        board: str = typer.Option("even-larger-4x4", "--board", help="Board preset or BoardSpec JSON."),
        robot_xml: Path | None = typer.Option(None, "--robot-xml", help="Render this MJCF or URDF, not the Panda."),
        hand_body: str | None = typer.Option(None, "--hand-body", help="Body of --robot-xml carrying the board."),
        out: Path = typer.Option(Path("render_test.png"), "--out", help="Output PNG with the detection overlay."),
        viewer: bool = typer.Option(
            False, "--viewer", help="Open MuJoCo's interactive viewer to pose the arm by hand."
        ),
    ) -> None:
        """Render the robot with its hand board from the default camera and overlay the detected markers."""
        from exocal import boards
        from exocal.errors import ExocalError
        from exocal.geometry import kinematics

        if joints is not None and pose_index is not None:
            raise ExocalError("give either --joints or --pose-index, not both")
        spec = boards.load_board(board)
        q_given = parse_joints(joints) if joints is not None else None
        check_list = poses is not None
        poses = poses or EXAMPLE_POSES
        if viewer:
            from exocal.sim.viewer import has_display, run_viewer

            if not has_display():
                raise ExocalError(
                    "--viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set): run it on a desktop session, "
                    "or use `exocal render-test --joints ...` to render poses headless"
                )

            q_final = run_viewer(spec, str(robot_xml) if robot_xml else None, hand_body, q_given)
            console.print(
                f"joint vector for a pose list [rad]: {[round(float(v), 4) for v in q_final]}", highlight=False
            )
            return

        import numpy as np

        from exocal.geometry import se3
        from exocal.sim.capture import load_pose_list
        from exocal.sim.render_check import annotate, check_render
        from exocal.sim.scene import RobotScene

        with RobotScene(board=spec, robot_xml=str(robot_xml) if robot_xml else None, hand_body=hand_body) as scene:
            if q_given is not None:
                q = kinematics.check_joint_limits(scene, q_given, where="--joints")
                label = "--joints"
            else:
                try:
                    plist = load_pose_list(poses, robot=scene)
                except ExocalError as exc:
                    if robot_xml is None or check_list:
                        raise
                    raise ExocalError(  # the default list is the Panda's: it may not fit this robot
                        f"--robot-xml {robot_xml}: give its joints (--joints q1,...) or a pose list for it (--poses); "
                        f"the default pose list is the Panda's ({exc})"
                    ) from None
                idx = 0 if pose_index is None else pose_index
                if not 0 <= idx < len(plist.poses):
                    raise ExocalError(
                        f"--pose-index {idx}: {poses} has {len(plist.poses)} poses (valid 0..{len(plist.poses) - 1})"
                    )
                q = kinematics.check_joint_limits(scene, plist.poses[idx], where=f"{poses}: poses[{idx}]")
                label = f"pose {idx} of {poses.name}"
            image = scene.render(q)
            result = check_render(scene, q, image)
            T_base_in_cam = se3.invert(scene.T_cam_in_world_at(q))
        overlay = annotate(image, result, scene.camera.K)

        from exocal.report import pictures
        from exocal.report.verdict import SMALL_MARKER_PX, detection_verdict

        n_all = len(spec.ids)
        size = "n/a" if result.marker_px is None else f"{result.marker_px:.1f} px"
        residual = "" if result.rms_px is None else f", PnP residual {result.rms_px:.2f} px"
        caption = [f"{label}: {result.n_markers}/{n_all} markers of {spec.name or board}, {size}{residual}"]
        if result.pose_err is not None:
            caption.append(f"PnP board pose vs ground truth {result.pose_err[0]:.2f} mm, {result.pose_err[1]:.3f} deg")
        overlay = pictures.board_view(
            overlay,
            result.corners_px.reshape(-1, 2),
            caption,
            scene.camera.K,
            None,
            T_base_in_cam,
            "robot base (world)",
        )
        verdict = detection_verdict(result.n_markers, n_all, result.marker_px, result.rms_px, what="hand board")
        pictures.write_png(out, overlay, verdict)
        if check_list:
            from exocal.cli.commands.pose_check import check_pose_list

            check_pose_list(scene, np.asarray(load_pose_list(poses, robot=scene).poses), str(poses))
        corners = ""
        if result.chessboard_ids is not None:
            corners = (
                f" and [bold]{len(result.chessboard_ids)}/{len(boards.geometry(spec).points)}[/] chessboard corners"
            )
        from rich.markup import escape

        name = escape(str(spec.name or board))
        console.print(
            f"{label}: found [bold]{result.n_markers}/{n_all}[/] markers{corners} of {name}, "
            f"median marker edge {size}; wrote {escape(str(out))} ({verdict.level})",
            highlight=False,
        )
        if result.pose_err is not None:
            console.print(
                f"PnP board pose vs ground truth: {result.pose_err[0]:.2f} mm, {result.pose_err[1]:.3f} deg "
                f"(rms {result.rms_px:.3f} px)",
                highlight=False,
            )
        from exocal.cli.ui import warn

        if result.n_markers == 0:
            warn(result.miss_reason or "no marker found")
        elif result.marker_px is not None and result.marker_px < SMALL_MARKER_PX:
            warn(
                f"markers are only {result.marker_px:.1f} px: 6x6 markers were seen to fail below "
                f"~{SMALL_MARKER_PX:.0f} px; move the board closer or use a bigger board"
            )
        elif result.n_markers < n_all:
            warn(f"{n_all - result.n_markers} markers of the board were not detected (occluded or out of view?)")
        if verdict.level == "FAIL":  # a check a script can gate on, as verify
            raise typer.Exit(1)
