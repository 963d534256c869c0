"""cli.flags: core messages name parameters; the command line shows them as flags."""

from __future__ import annotations

import typer
from typer.testing import CliRunner

from exocal.cli.flags import with_flags
from exocal.cli.ui import error_boundary
from exocal.errors import SolveError


def test_parameter_names_become_flags() -> None:
    assert with_flags("excluded by use_frames") == "excluded by --use-frames"
    assert with_flags("fix_intrinsics needs K_hint") == "--fix-intrinsics needs K_hint"
    assert (
        with_flags("solve one group with use_frames 0-9 (or 10-17)")
        == "solve one group with --use-frames 0-9 (or 10-17)"
    )
    assert (
        with_flags("(or any MJCF: robot_xml with its hand_body)") == "(or any MJCF: --robot-xml with its --hand-body)"
    )
    # whole words only, and a flag is not rewritten twice
    assert with_flags("my_use_frames_list and --use-frames") == "my_use_frames_list and --use-frames"
    assert with_flags(with_flags("use_frames")) == "--use-frames"
    assert with_flags("custom_name here", {"custom_name": "--custom"}) == "--custom here"


def test_error_boundary_prints_the_flag() -> None:
    app = typer.Typer()

    @app.command()
    @error_boundary
    def fail() -> None:
        raise SolveError("the camera moved; solve one group with use_frames 0-9")

    res = CliRunner().invoke(app, [])
    assert res.exit_code == 1
    assert "solve one group with --use-frames 0-9" in res.output
