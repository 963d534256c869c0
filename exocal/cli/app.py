"""The ``exocal`` command line: thin commands over the core.

Each subcommand lives in ``exocal/cli/commands/<module>.py`` and exposes ``register(app)``. The
root group loads a command's module only when that command runs (or its own ``--help`` is asked
for): ``exocal --help`` lists the commands from the table below without importing numpy, OpenCV,
scipy, pydantic models, mujoco or roslibpy. A test checks the table against the commands' own help.
"""

from __future__ import annotations

import sys

from exocal.cli.early_start import keep_freed_memory, prefetch_for_argv, single_threaded_blas

# before numpy is imported (OpenBLAS reads its thread count as it loads)
single_threaded_blas()
keep_freed_memory()
# before typer and the rest are imported: `exocal solve CAPTURE` starts decoding its frames on the idle core
prefetch_for_argv(sys.argv[1:])

import gc
import importlib

import typer
from typer import _click as click  # typer's own click (its classes are what TyperGroup takes)
from typer.core import TyperCommand

from exocal import __version__
from exocal.cli.help_text import TidyGroup, tidy_help

#: command name -> (module in exocal.cli.commands, the short help ``exocal --help`` lists)
COMMANDS: dict[str, tuple[str, str]] = {
    "print-board": (
        "print_board",
        "Write BOARD as a PDF page (plus PNG and spec JSON) to print at 100 % / actual size.",
    ),
    "render-test": (
        "render_test",
        "Render the robot with its hand board from the default camera and overlay the detected markers.",
    ),
    "drive-poses": (
        "drive_poses",
        "Drive the arm through POSES with smooth, velocity-limited moves, starting from the measured joints.",
    ),
    "capture": (
        "capture",
        "Capture a calibration folder: at each settled pose a fresh frame, the measured joints and FK.",
    ),
    "preview": (
        "preview",
        "Serve a live preview page: the frame with detected markers, marker size, distance, residual, coverage.",
    ),
    "solve": ("solve", "Solve camera and board poses (and intrinsics) from a capture folder."),
    "pool-pnp": ("pool_pnp", "Camera pose in one arm base from PnP pooled over many frames of its base board."),
    "bimanual": ("bimanual", "Place both arm bases in the left base's frame (world) from one scene camera."),
    "verify": (
        "verify",
        "Predict held-out frames through the calibrated chain; exit 0 within thresholds, 1 otherwise.",
    ),
    "export": (
        "export",
        "Write the result's transforms (child pose in parent) as a static TF command, launch file, URDF or YAML.",
    ),
    "publish": (
        "publish",
        "Publish the result's transforms as tf2_msgs/TFMessage on /tf_static (latched) over rosbridge.",
    ),
    "schema": ("schema_export", "Export JSON Schemas of every exocal file format to OUT."),
    "import": (
        "import_data",
        "Convert FORMAT data at SOURCE into a capture folder (capture.json + frames/) for `exocal solve`.",
    ),
}
COMMAND_MODULES = list(dict.fromkeys(module for module, _ in COMMANDS.values()))


def load_command(name: str) -> click.Command:
    """The click command ``name`` built from its module's ``register`` (imports the module)."""
    sub = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    importlib.import_module(f"exocal.cli.commands.{COMMANDS[name][0]}").register(sub)
    tidy_help(sub)  # units in brackets stay visible; flags show no <bool>
    cmd = typer.main.get_command(sub)
    cmd.name = name
    return cmd


class LazyGroup(TidyGroup):
    """The root group: real commands are built on first use; listings show a light stand-in."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(dict.fromkeys([*COMMANDS, *super().list_commands(ctx)]))

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in self.commands or cmd_name not in COMMANDS:
            return super().get_command(ctx, cmd_name)
        short = COMMANDS[cmd_name][1]
        return TyperCommand(cmd_name, help=short, short_help=short)  # for the listing only

    def resolve_command(
        self, ctx: click.Context, args: list[str]
    ) -> tuple[str | None, click.Command | None, list[str]]:
        name = args[0] if args else None
        if name is not None and ctx.token_normalize_func is not None:
            name = ctx.token_normalize_func(name)
        if name in COMMANDS and name not in self.commands:
            self.add_command(load_command(name), name)
        return super().resolve_command(ctx, args)


app = typer.Typer(
    name="exocal",
    help="Fiducial (ArUco) camera-to-robot calibration.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    cls=LazyGroup,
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


#: Python's cyclic garbage collector for a short-lived command: a first-generation pass every this many
#: new container objects (Python's default 700), older generations rarely. Importing typer, pydantic,
#: numpy and the schema creates ~10^5 objects that live until exit; at the defaults the collector ran
#: ~140 times over them in a real `exocal solve` (~40 ms of CPU, more wall while the detection
#: threads wait for the GIL).
GC_THRESHOLDS = (10_000, 10, 10)


def main() -> None:
    """The ``exocal`` entry point. At exit, every object is frozen out of the collector first: the
    interpreter's final collections over them cost ~50 ms and free nothing a process that ends needs."""
    gc.set_threshold(*GC_THRESHOLDS)
    try:
        app()
    finally:
        gc.freeze()


if __name__ == "__main__":
    main()
