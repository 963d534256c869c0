"""Help text that reads right under rich markup.

Typer renders option help as rich markup, which swallows bracketed units (``[s]`` reads as a
strike tag; ``[m]``, ``[px]``, ``[rad/s]`` vanish) and shows a ``<bool>`` type on flags.
:func:`tidy_help` makes every command of the app escape the brackets of its parameters' help and
give flags an empty metavar, so help strings are written as plain text.

On a narrow terminal typer's options table shrinks every column alike and cuts long flag names
(``--assume-exact-bo…`` at 80 columns); the tidy commands keep the name columns whole and let
the help column wrap instead (:func:`_whole_names`).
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


def _whole_names(table: type[Any]) -> type[Any]:
    """typer's options table (``table``: rich's Table) with every column but the last (the help) kept unwrapped:
    rich then narrows only the help column to fit the terminal, and a flag name is never cut (nor a word of the
    help: it folds). Built when help is asked for: rich's table modules stay out of the CLI's start-up."""
    from rich.text import Text

    class WholeNames(table):  # type: ignore[misc, valid-type]
        def add_row(self, *renderables: Any, **kwargs: Any) -> None:
            super().add_row(*renderables, **kwargs)
            for c in self.columns[:-1]:
                c.no_wrap = True
            # a word wider than the help column breaks rather than being cut (typer groups the help's parts in
            # Columns)
            for part in getattr(renderables[-1], "renderables", [renderables[-1]]) if renderables else []:
                if isinstance(part, Text):
                    part.overflow = "fold"

    return WholeNames


class TidyCommand(TyperCommand):
    def get_params(self, ctx: Any) -> list[Any]:
        params = super().get_params(ctx)
        for p in params:
            tidy_param(p)
        return params

    def format_help(self, ctx: Any, formatter: Any) -> None:
        from rich.table import Table
        from typer import rich_utils  # here: ~0.1 s of imports, which only help needs

        if getattr(rich_utils, "Table", None) is not Table:  # another typer layout: leave it alone
            return super().format_help(ctx, formatter)
        rich_utils.Table = _whole_names(Table)  # type: ignore[misc]
        try:
            return super().format_help(ctx, formatter)
        finally:
            rich_utils.Table = Table  # type: ignore[misc]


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
