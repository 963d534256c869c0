"""An option group (a dataclass of typer options) becomes the command's own options and comes back as one value."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import pytest
import typer
from typer.testing import CliRunner

from exocal.cli.option_groups import expand_option_groups
from exocal.cli.ui import error_boundary

runner = CliRunner()


@dataclass(frozen=True)
class Speed:
    rate: Annotated[float, typer.Option("--rate", help="Command rate [Hz].", rich_help_panel="Motion")] = 100.0
    auto: Annotated[bool, typer.Option("--auto", help="Do not ask.")] = False


def app_with(seen: list) -> typer.Typer:
    app = typer.Typer()

    @app.command()
    @error_boundary
    @expand_option_groups
    def go(
        name: Annotated[str, typer.Argument(help="A name.")],
        speed: Speed = Speed(),
        loud: Annotated[bool, typer.Option("--loud", help="Shout.")] = False,
    ) -> None:
        seen.append((name, speed, loud))
        if speed.rate < 0:
            from exocal.errors import ExocalError

            raise ExocalError("`rate`: expected >= 0")

    return app


def test_the_fields_are_options_and_the_command_gets_one_instance() -> None:
    seen: list = []
    r = runner.invoke(app_with(seen), ["arm", "--rate", "50", "--auto", "--loud"])
    assert r.exit_code == 0, r.output
    assert seen == [("arm", Speed(rate=50.0, auto=True), True)]
    r = runner.invoke(app_with(seen), ["arm"])
    assert r.exit_code == 0 and seen[-1] == ("arm", Speed(), False)


def test_help_lists_the_fields_in_place_with_their_help_and_panel() -> None:
    r = runner.invoke(app_with([]), ["--help"], env={"COLUMNS": "100"})
    assert r.exit_code == 0
    assert "Command rate [Hz]." in r.output and "Motion" in r.output
    assert r.output.index("--auto") < r.output.index("--loud")  # field order, then the command's next option


def test_core_messages_name_the_field_flags() -> None:
    r = runner.invoke(app_with([]), ["arm", "--rate", "-1"])
    assert r.exit_code == 1 and "--rate: expected >= 0" in r.output


def test_a_field_that_clashes_with_a_parameter_is_refused() -> None:
    def go(speed: Speed = Speed(), rate: float = 1.0) -> None: ...

    with pytest.raises(TypeError, match="clash with other parameters: rate"):
        expand_option_groups(go)
