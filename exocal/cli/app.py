"""The ``exocal`` command line: thin commands over the core.

Each subcommand lives in ``exocal/commands/<name>.py`` and exposes ``register(app)``.
Heavy imports (cv2, mujoco, roslibpy) happen inside the commands so that
``exocal --help`` stays fast.
"""

from __future__ import annotations

import importlib

import typer

from exocal import __version__
from exocal.cli.help_text import tidy_help

COMMAND_MODULES = [
    "print_board",
    "render_test",
    "drive_poses",
    "capture",
    "preview",
    "solve",
    "pool_pnp",
    "bimanual",
    "verify",
    "export",
    "publish",
    "schema_export",
    "import_data",
]

app = typer.Typer(
    name="exocal",
    help="Fiducial (ArUco) camera-to-robot calibration.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"exocal {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Show the version."),
) -> None:
    """Fiducial (ArUco) camera-to-robot calibration."""


for _name in COMMAND_MODULES:
    importlib.import_module(f"exocal.cli.commands.{_name}").register(app)
tidy_help(app)  # units in brackets stay visible; flags show no <bool>


def main() -> None:
    app()
