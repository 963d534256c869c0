"""`exocal drive-poses`: move the arm through a pose list over rosbridge (or the simulated robot)."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from exocal.cli import ui
from exocal.cli.commands import driver_options as do
from exocal.cli.commands import motion_options as mo
from exocal.cli.option_groups import expand_option_groups
from exocal.errors import ExocalError
from exocal.geometry import kinematics
from exocal.schema import PoseList
from exocal.schema import json_io as io


@contextlib.contextmanager
def open_link(
    config: Any,
    motion: mo.MotionOptions,
    model: kinematics.RobotModel,
    read_only: bool = False,
    action: str = do.DEFAULT_ACTION,
) -> Iterator[tuple[Any, Any]]:
    """(connected RosbridgeLink, SimBridge or None); the simulated robot starts first with --sim."""
    from dataclasses import replace

    from exocal.robot.rosbridge import RosbridgeLink
    from exocal.robot.sim_bridge import SimBridge

    bridge = None
    link = None
    try:
        if motion.sim:
            bridge = SimBridge(
                model=model,
                tau_s=motion.sim_lag,
                state_topic=config.state_topic_full,
                command_topic=config.command_topic_full,
                action=action,
                time_scale=motion.time_scale,
            )
            port = bridge.start()
            config = replace(config, host="127.0.0.1", port=port)
            scale = f", {motion.time_scale:g}x real time" if motion.time_scale != 1 else ""
            ui.console.print(
                f"simulated robot ({model.name}{scale}) listening on ws://127.0.0.1:{port}", highlight=False
            )
        link = RosbridgeLink(config, read_only=read_only)
        link.connect(config.timeout_s)
        yield link, bridge
    finally:
        if link is not None:
            link.close()
        if bridge is not None:
            bridge.stop()


@contextlib.contextmanager
def open_tf(config: Any, frames: tuple[str, str], stale_s: float, timeout_s: float) -> Iterator[Any]:
    """A connected TF hand-pose source (``TfPoseSource.T_hand_in_world``) on the link's rosbridge."""
    from exocal.robot.tf_listener import TfPoseSource, TfSettings

    src = TfPoseSource(TfSettings(frames[0], frames[1], stale_s=stale_s, timeout_s=timeout_s), config.host, config.port)
    try:
        src.connect(config.timeout_s)
        pose = src.wait_for_pose(config.timeout_s)
        ui.console.print(f"hand poses from TF: {' -> '.join(pose.chain)}", highlight=False, markup=False)
        yield src.T_hand_in_world
    finally:
        src.close()


def load_poses(
    path: Path,
    robot: str | None,
    urdf: Path | None = None,
    base_link: str | None = None,
    hand_link: str | None = None,
) -> tuple[kinematics.RobotModel, np.ndarray]:
    """Robot model (--robot, --urdf or the list's) and (m, n) poses [rad], checked against its joints and limits."""
    from exocal.cli.commands.robot_options import resolve_robot
    from exocal.robot.driver import check_poses

    pl = io.load_model(PoseList, path)
    model = resolve_robot(robot, urdf, base_link, hand_link, default=pl.robot)
    if len(pl.joint_names) != len(model.joint_names):
        raise ExocalError(
            f"{path}: joint_names lists {len(pl.joint_names)} joints, {model.name} has {len(model.joint_names)}"
        )
    poses = kinematics.in_model_order(pl.poses, pl.joint_names, model, str(path))  # the values go by name
    return model, check_poses(model, poses, str(path))


def console_prompt(text: str) -> str:
    from rich.markup import escape

    return ui.console.input(f"[bold]{escape(text)}[/] ")


def format_duration(seconds: float) -> str:
    s = max(0, round(seconds))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class PoseProgress:
    """``pose k/N`` (the distinct poses reached: going back to one does not count it twice) and an ETA (mean time
    per move so far times the poses left) for each settled pose."""

    def __init__(self, total: int, time_scale: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.total, self.time_scale, self.clock = total, time_scale, clock
        self.t0 = clock()
        self.moves = 0
        self.reached: set[int] = set()

    @property
    def done(self) -> int:
        return len(self.reached)

    def line(self, r: Any) -> str:
        self.moves += 1
        self.reached.add(r.index)
        elapsed = self.clock() - self.t0
        left = max(0, self.total - self.done)
        eta = elapsed / self.moves * left
        real = ""
        if self.time_scale != 1.0 and left:
            real = f" (~{format_duration(eta * self.time_scale)} at real speed)"
        return (
            f"pose {r.index}: reached, max error [bold]{np.degrees(r.error_rad):.3f} deg[/] ({r.worst_joint}); "
            f"moved {r.segment_s:.1f} s, settled {r.settle_s:.2f} s; [bold]pose {self.done}/{self.total}[/], "
            + (f"ETA {format_duration(eta)}{real}" if left else "all done")
        )

    def __call__(self, r: Any) -> None:
        ui.console.print(self.line(r), highlight=False)


def register(app: typer.Typer) -> None:
    @app.command("drive-poses")
    @ui.error_boundary
    @expand_option_groups
    def drive_poses(
        poses: Annotated[Path, typer.Argument(help="Pose list JSON (exocal.poses/1).")],
        motion: mo.MotionOptions = mo.MotionOptions(),
        driving: do.DriverOptions = do.DriverOptions(),
        check: Annotated[
            bool,
            typer.Option(
                "--check",
                help="Only predict the calibration quality of POSES; exit 1 if poor.",
                rich_help_panel=mo.OUTPUT,
            ),
        ] = False,
        calibration: Annotated[
            Path | None,
            typer.Option(
                "--calibration", help="[--check] Use this station's calibration.json setup.", rich_help_panel=mo.OUTPUT
            ),
        ] = None,
    ) -> None:
        """Drive the arm through POSES with smooth, velocity-limited moves, starting from the measured joints."""

        model, q_poses = load_poses(poses, motion.robot, motion.urdf, motion.base_link, motion.hand_link)
        if check:
            from exocal.cli.commands.pose_check import check_pose_list

            raise typer.Exit(0 if check_pose_list(model, q_poses, str(poses), calibration) else 1)
        settings = motion.drive_settings()
        config = motion.link_config(model)
        fjt = driving.trajectory()
        notify = lambda m: ui.console.print(m, highlight=False)  # noqa: E731
        with (
            open_link(config, motion, model, read_only=fjt, action=driving.action) as (link, _bridge),
            do.make_driver(driving, link, model, settings, notify) as the_driver,
        ):
            st = the_driver.wait_first_state()
            ui.console.print(f"measured start: {np.round(st.positions_rad, 3).tolist()} rad", highlight=False)
            out = the_driver.run(
                list(enumerate(q_poses)),
                auto=motion.auto,
                prompt=None if motion.auto else console_prompt,
                on_settled=PoseProgress(len(q_poses), motion.time_scale),
            )
        worst = max((r.error_rad for r in out.reports), default=0.0)
        ui.console.print(
            f"[bold]{out.status}[/]: {len(out.reports)} moves, {out.n_commands} commands, "
            f"worst settle error {np.degrees(worst):.3f} deg",
            highlight=False,
        )
