"""The CLI boundary: one-line errors and warnings print user text literally (no rich markup)."""

import typer
from typer.testing import CliRunner

from exocal.cli.ui import error_boundary, warn
from exocal.errors import ExocalError


def _app() -> typer.Typer:
    app = typer.Typer()

    @app.command()
    @error_boundary
    def run(kind: str = "error") -> None:
        if kind == "warn":
            warn("install 'exocal[realsense]' for [bold]that[/bold]")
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
