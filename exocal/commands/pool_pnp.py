"""`exocal pool-pnp` (not built yet)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    @app.command("pool-pnp", help="(not built yet)")
    def _cmd() -> None:
        typer.echo("exocal pool-pnp is not built yet", err=True)
        raise typer.Exit(2)
