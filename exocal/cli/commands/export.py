"""`exocal export`: a result (calibration.json, pool_pnp.json, bimanual.json) as a file ROS loads."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated

import typer

from exocal.cli.ui import error_boundary

Parent = Annotated[
    str | None,
    typer.Option(
        "--parent",
        help="Parent frame (default: the result's world or base: world, hand, <arm>_arm_base).",
    ),
]
Child = Annotated[
    str | None,
    typer.Option("--child", help="Camera frame (default: <camera>_optical_frame, or <camera>_link with link)."),
]
ChildConvention = Annotated[
    str,
    typer.Option(
        "--child-convention",
        help="optical: the camera's OpenCV axes (x right, y down, z forward); "
        "link: ROS camera_link axes (x forward, y left, z up).",
    ),
]


def register(app: typer.Typer) -> None:
    @app.command("export")
    @error_boundary
    def export(
        result: Annotated[Path, typer.Argument(help="calibration.json, pool_pnp.json or bimanual.json.")],
        to: Annotated[str, typer.Option("--to", help="static-tf | ros2-launch | urdf | easy-handeye | json")],
        out: Annotated[Path, typer.Option("--out", help="File to write.")],
        parent: Parent = None,
        child: Child = None,
        child_convention: ChildConvention = "optical",
    ) -> None:
        """Write the result's transforms (child pose in parent) as a static TF command, launch file, URDF or YAML."""
        from exocal.cli.pose_text import print_transforms
        from exocal.errors import ExocalError
        from exocal.files import result_frames, ros_export
        from exocal.schema.json_io import atomic_write_text, check_output_folder

        if to not in ros_export.FORMATS:
            raise ExocalError(f"--to '{to}': expected one of {', '.join(ros_export.FORMATS)}")
        if child_convention not in result_frames.CONVENTIONS:
            raise ExocalError(
                f"--child-convention '{child_convention}': expected one of {', '.join(result_frames.CONVENTIONS)}"
            )
        if out.is_dir():
            raise ExocalError(f"--out {out}: is a folder; expected a file name")
        if out.exists() and out.resolve() == result.resolve():
            raise ExocalError(f"--out {out}: would overwrite the result it exports")
        check_output_folder(out.parent, f"--out {out}")  # its folder is writable, before any work
        res = result_frames.load_result(result)
        transforms = result_frames.result_transforms(res, parent, child, child_convention)  # type: ignore[arg-type]
        text = ros_export.render(transforms, to, str(result), child_convention)
        replaced = out.is_file()
        atomic_write_text(out, text)
        if to == "static-tf":  # a shell script: runnable by whoever may read it (where the disk allows)
            with contextlib.suppress(OSError):
                mode = out.stat().st_mode
                out.chmod(mode | (mode & 0o444) >> 2)
        from exocal.cli.pose_text import intrinsics_line
        from exocal.schema import CalibrationResult

        k_line = intrinsics_line(res.K, res.dist, str(result)) if isinstance(res, CalibrationResult) else None
        print_transforms(transforms, [out], {out: "replaced the earlier file"} if replaced else None, k_line)
