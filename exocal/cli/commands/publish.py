"""`exocal publish`: send a result's transforms to a robot over rosbridge, latched on /tf_static."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from exocal.cli.commands.export import Child, ChildConvention, Parent
from exocal.cli.ui import error_boundary


def register(app: typer.Typer) -> None:
    @app.command("publish")
    @error_boundary
    def publish(
        result: Annotated[Path, typer.Argument(help="calibration.json, pool_pnp.json or bimanual.json.")],
        host: Annotated[str, typer.Option("--host", help="rosbridge host.")] = "localhost",
        port: Annotated[int, typer.Option("--port", help="rosbridge port.")] = 9090,
        timeout: Annotated[float, typer.Option("--timeout", help="rosbridge connect timeout [s].")] = 5.0,
        parent: Parent = None,
        child: Child = None,
        child_convention: ChildConvention = "optical",
        hold: Annotated[
            float | None,
            typer.Option(
                "--hold",
                help="Keep the latched publisher this long [s], then exit (default: until Ctrl-C; "
                "rosbridge drops it when exocal disconnects).",
            ),
        ] = None,
    ) -> None:
        """Publish the result's transforms as tf2_msgs/TFMessage on /tf_static (latched) over rosbridge."""
        from exocal.cli.pose_text import print_transforms
        from exocal.cli.ui import console
        from exocal.errors import ExocalError, RobotLinkError
        from exocal.files import result_frames, ros_export
        from exocal.robot.tf_publish import TF_STATIC_TOPIC, StaticTfPublisher, StaticTransform

        if child_convention not in result_frames.CONVENTIONS:
            raise ExocalError(
                f"--child-convention '{child_convention}': expected one of {', '.join(result_frames.CONVENTIONS)}"
            )
        if hold is not None and not hold >= 0:
            raise ExocalError(f"--hold: expected a number of seconds >= 0, got {hold}")
        from exocal.cli.options import check_host, check_number, check_port

        check_host("--host", host)
        check_port("--port", port)
        check_number("--timeout", timeout, unit="s")
        res = result_frames.load_result(result)
        transforms = result_frames.result_transforms(res, parent, child, child_convention)  # type: ignore[arg-type]
        ros_export.check_frames(transforms)
        pub = StaticTfPublisher(host, port)
        pub.connect(timeout)
        try:
            pub.publish([StaticTransform(t.parent, t.child, t.T_child_in_parent) for t in transforms])
            print_transforms(transforms, [])
            console.print(
                f"published {len(transforms)} transform(s) on {TF_STATIC_TOPIC} (latched) to {pub.url}"
                + ("" if hold == 0 else "; holding " + ("until Ctrl-C" if hold is None else f"{hold:g} s")),
                highlight=False,
            )
            t_end = None if hold is None else time.monotonic() + hold
            try:
                while t_end is None or time.monotonic() < t_end:
                    if not pub.is_connected:
                        raise RobotLinkError(
                            f"lost the connection to rosbridge at {pub.url}: /tf_static no longer held"
                        )
                    time.sleep(0.05 if t_end is None else max(0.0, min(0.05, t_end - time.monotonic())))
            except KeyboardInterrupt:
                console.print("stopped: the latched transforms end with the connection", highlight=False)
            if hold == 0:
                time.sleep(0.2)  # let the socket hand the message over before closing
        finally:
            pub.close()
