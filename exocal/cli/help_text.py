"""Help text that reads right under rich markup.

Typer renders option help as rich markup, which swallows bracketed units (``[s]`` reads as a
strike tag; ``[m]``, ``[px]``, ``[rad/s]`` vanish) and shows a ``<bool>`` type on flags.
:func:`tidy_help` makes every command of the app escape the brackets of its parameters' help and
give flags an empty metavar, so help strings are written as plain text.
"""

from __future__ import annotations

from typing import Any

import typer
from rich.markup import escape
from typer.core import TyperCommand, TyperGroup


def tidy_param(param: Any) -> None:
    """Escape rich markup in the help of ``param`` and hide the type of a flag (idempotent)."""
    if getattr(param, "_exocal_tidy", False):
        return
    help_text = getattr(param, "help", None)
    if help_text:
        param.help = escape(help_text)
    if getattr(param, "is_flag", False) and getattr(param, "metavar", "") is None:
        param.metavar = ""
    param._exocal_tidy = True


class TidyCommand(TyperCommand):
    def get_params(self, ctx: Any) -> list[Any]:
        params = super().get_params(ctx)
        for p in params:
            tidy_param(p)
        return params


class TidyGroup(TyperGroup):
    def get_params(self, ctx: Any) -> list[Any]:
        params = super().get_params(ctx)
        for p in params:
            tidy_param(p)
        return params


def tidy_help(app: typer.Typer) -> None:
    """Give the app and every registered command (without its own class) the tidy help."""
    if not isinstance(app.info.cls, type):
        app.info.cls = TidyGroup
    for cmd in app.registered_commands:
        if cmd.cls is None or cmd.cls is TyperCommand:
            cmd.cls = TidyCommand


__all__: list[Any] = ["TidyCommand", "TidyGroup", "tidy_help", "tidy_param"]
