"""The CLI boundary: one-line errors and warnings print user text literally (no rich markup)."""

import typer
from typer.testing import CliRunner

from exocal.cli.ui import cli_text, error_boundary, warn
from exocal.errors import ExocalError


def _app() -> typer.Typer:
    app = typer.Typer()

    @app.command()
    @error_boundary
    def run(
        kind: str = "error",
        robot_xml: str = typer.Option("", "--robot-xml"),
        timeout: float = typer.Option(1.0, "--timeout"),
        fix: bool = typer.Option(False, "--fix-it/--refine-it"),
    ) -> None:
        if kind == "warn":
            warn("install 'exocal[realsense]' for [bold]that[/bold]")
            return
        if kind == "params":
            raise ExocalError("`robot_xml` x.xml needs `hand_body`; see `timeout_s` and `fix` (not robot_xml)")
        if kind == "warn-params":
            warn("`robot_xml` is ignored")
            return
        raise ExocalError("needs pip install 'exocal[realsense]' (see [docs])")

    return app


def test_error_exits_1_with_the_message_verbatim():
    r = CliRunner().invoke(_app(), [])
    assert r.exit_code == 1
    assert "error: needs pip install 'exocal[realsense]' (see [docs])" in r.output.replace("\n", "")


def test_warning_keeps_brackets():
    r = CliRunner().invoke(_app(), ["--kind", "warn"])
    assert r.exit_code == 0
    assert "install 'exocal[realsense]' for [bold]that[/bold]" in r.output.replace("\n", "")


def test_core_parameters_become_the_commands_flags():
    r = CliRunner().invoke(_app(), ["--kind", "params"])
    assert r.exit_code == 1
    # options by their flag (aliases: timeout_s -> --timeout), unknown names keep their backticks, plain words stay
    assert "error: --robot-xml x.xml needs `hand_body`; see --timeout and --fix-it (not robot_xml)" in r.output
    r = CliRunner().invoke(_app(), ["--kind", "warn-params"])
    assert r.exit_code == 0 and "warning: --robot-xml is ignored" in r.output


def test_outside_a_command_messages_keep_parameter_names():
    assert cli_text("`robot_xml` x.xml: not found") == "`robot_xml` x.xml: not found"


def test_a_progress_bar_leaves_nothing_in_a_log() -> None:
    """Off a terminal (a pipe, a log, CliRunner) the transient bar is off: an error after it is the first line
    (the bar printed a blank line before it)."""
    from exocal.cli.ui import progress

    app = typer.Typer()

    @app.command()
    @error_boundary
    def run() -> None:
        for _ in progress(range(3), "detecting", total=3):
            pass
        raise ExocalError("stopped")

    r = CliRunner().invoke(app, [])
    assert r.exit_code == 1 and r.output == "error: stopped\n"
