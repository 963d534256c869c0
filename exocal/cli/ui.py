"""Shared terminal helpers for the CLI layer (rich). Core modules never import this."""

from __future__ import annotations

import contextvars
import functools
import inspect
import re
import typing
from collections.abc import Callable, Generator, Iterable
from typing import Any, TypeVar

import typer
from pydantic import ValidationError
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from exocal.errors import ExocalError

# soft wrap: a line of prose stays one line in a log or a pipe (rich wraps at 80 columns off a terminal, which broke
# grep on progress lines); a terminal wraps it on screen, and tables still fit the width
console = Console(soft_wrap=True)
err_console = Console(stderr=True, soft_wrap=True)

F = TypeVar("F", bound=Callable[..., Any])
T = TypeVar("T")


#: Core parameter names that differ from the command's option (core name -> the command's parameter name).
PARAMETER_ALIASES = {
    "timeout_s": "timeout",
    "max_velocity_rad_s": "max_velocity",
    "min_duration_s": "duration",
    "rate_hz": "rate",
    "state_timeout_s": "state_timeout",
    "settle_tol_rad": "settle_tol",
    "settle_timeout_s": "settle_timeout",
    "out_dir": "out",
    "out_pdf": "out",
    "robot_xml": "urdf",  # a robot description (URDF or MJCF): --urdf / --robot-xml
    "hand_body": "hand_link",
}
_PARAMETER = re.compile(r"`([A-Za-z_][A-Za-z0-9_]*)`")


#: The running command's flags (set by :func:`error_boundary` while the command runs).
_FLAGS: contextvars.ContextVar[dict[str, str] | None] = contextvars.ContextVar("exocal_cli_flags", default=None)


def command_flags(fn: Callable[..., Any]) -> dict[str, str]:
    """Parameter name -> how the user types it (``--robot-xml``, ``SOURCE``) for a typer command function."""
    flags = {}
    try:
        hints = typing.get_type_hints(fn, include_extras=True)
    except (NameError, TypeError):  # an annotation that does not resolve: options declared as defaults still count
        hints = {}
    for name, param in inspect.signature(fn).parameters.items():
        infos = [param.default, *getattr(hints.get(name), "__metadata__", ())]
        for info in infos:
            if isinstance(info, typer.models.OptionInfo):
                decls = [d.split("/")[0] for d in info.param_decls or ()]
                flags[name] = next((d for d in decls if d.startswith("--")), f"--{name.replace('_', '-')}")
            elif isinstance(info, typer.models.ArgumentInfo):
                flags[name] = name.upper()
    return flags


def cli_text(message: str) -> str:
    """A core message for the terminal: each `parameter` it names becomes the running command's flag.

    Core messages name parameters in backticks (`` `robot_xml` ``); outside a command, and for names
    the command has no option for, the backticks stay.
    """
    flags = _FLAGS.get() or {}

    def flag(m: re.Match[str]) -> str:
        name = m[1]
        return flags.get(name) or flags.get(PARAMETER_ALIASES.get(name, ""), m[0])

    return _PARAMETER.sub(flag, message)


def error_boundary(fn: F) -> F:
    """Turn ExocalError / ValidationError into a one-line message and exit code 1 (parameters named as flags)."""

    flags = command_flags(fn)

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        token = _FLAGS.set(flags)
        try:
            return fn(*args, **kwargs)
        except ExocalError as exc:
            err_console.print(f"[bold red]error:[/] {escape(cli_text(str(exc)))}", highlight=False, soft_wrap=True)
            raise typer.Exit(1) from None
        except ValidationError as exc:
            from exocal.schema.json_io import validation_message

            err_console.print(f"[bold red]error:[/] {escape(validation_message(exc))}", highlight=False, soft_wrap=True)
            raise typer.Exit(1) from None
        finally:
            _FLAGS.reset(token)

    return wrapper  # type: ignore[return-value]


def warn(message: str) -> None:
    err_console.print(f"[bold yellow]warning:[/] {escape(cli_text(message))}", highlight=False, soft_wrap=True)


def progress(items: Iterable[T], description: str, total: int | None = None) -> Generator[T, None, None]:
    """Iterate with a rich progress bar (on stderr, transient)."""
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
        disable=not err_console.is_terminal,  # a transient bar leaves a blank line in a log or a pipe
    ) as bar:
        task = bar.add_task(description, total=total)
        for item in items:
            yield item
            bar.advance(task)
