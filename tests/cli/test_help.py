"""--help reads right: every bracketed unit in an option's help is shown, flags show no type, capture and
drive-poses group their options into panels."""

from __future__ import annotations

import re

import pytest
from typer.testing import CliRunner

from exocal.cli.app import COMMANDS as COMMAND_TABLE
from exocal.cli.app import app, load_command

runner = CliRunner()
WIDE = {"COLUMNS": "400", "TERMINAL_WIDTH": "400"}
UNIT = re.compile(r"\[[^\]\s]+\]")  # [s], [m], [rad/s], [px], [--sim] ...
COMMANDS = sorted(COMMAND_TABLE)  # every command (the root group builds them lazily)


def _help(name: str) -> str:
    r = runner.invoke(app, [name, "--help"], env=WIDE)
    assert r.exit_code == 0, r.output
    return " ".join(r.output.split())


def _raw_help(name: str) -> list[tuple[str, str, bool]]:
    cmd = load_command(name)
    out = []
    for p in cmd.params:
        text = (p.help or "").replace("\\[", "[")
        out.append((p.opts[0], text, bool(getattr(p, "is_flag", False))))
    return out


def test_units_in_brackets_survive_in_every_commands_help() -> None:
    checked = 0
    for name in COMMANDS:
        shown = _help(name)
        assert "\\[" not in shown, f"{name}: an escaped bracket shows in --help"
        for opt, text, _flag in _raw_help(name):
            for unit in UNIT.findall(text):
                assert unit in shown, f"{name} {opt}: '{unit}' missing from --help"
                checked += 1
    assert checked >= 20  # the check ran over many units


def test_duration_shows_seconds() -> None:
    assert "Minimum duration of each move [s]." in _help("drive-poses")


@pytest.mark.parametrize("name", COMMANDS)
def test_no_bool_metavar(name: str) -> None:
    assert "<bool>" not in _help(name)


def test_no_bool_metavar_on_the_root_help() -> None:
    r = runner.invoke(app, ["--help"], env=WIDE)
    assert r.exit_code == 0 and "--version" in r.output and "<bool>" not in r.output


def _panels(output: str) -> dict[str, str]:
    """option -> the panel whose box lists it."""
    where, panel = {}, ""
    for line in output.splitlines():
        m = re.match(r"\s*╭─ ([A-Za-z ]+?) ─", line)
        if m:
            panel = m.group(1)
        opt = re.match(r"\s*│\s*\*?\s*(--[a-z][a-z-]*)", line)
        if opt:
            where.setdefault(opt.group(1), panel)
    return where


@pytest.mark.parametrize("name", ["capture", "drive-poses"])
def test_options_are_grouped_into_panels(name: str) -> None:
    r = runner.invoke(app, [name, "--help"], env=WIDE)
    where = _panels(r.output)
    assert where["--host"] == where["--port"] == where["--state-topic"] == "Robot link", where
    assert where["--duration"] == where["--max-velocity"] == where["--auto"] == "Motion", where
    assert where["--sim"] == where["--time-scale"] == "Simulated robot", where
    if name == "capture":
        assert where["--out"] == where["--resume"] == "Output" and where["--camera"] == "Camera", where
    else:
        assert where["--check"] == "Output", where


def test_no_help_mentions_a_spec_users_do_not_have() -> None:
    for name in COMMANDS:
        assert "SPEC" not in _help(name), name


def test_tidy_param_is_idempotent() -> None:
    from types import SimpleNamespace

    from exocal.cli.help_text import tidy_param

    p = SimpleNamespace(help="Wait [s].", is_flag=True, metavar=None)
    tidy_param(p)
    tidy_param(p)
    assert p.help == "Wait \\[s]." and p.metavar == ""


@pytest.mark.parametrize("name", COMMANDS)
def test_every_flag_reads_whole_at_80_columns(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """A narrow terminal wraps the help column; it never cuts a flag name (typer's table cut
    `--assume-exact-board` to `--assume-exact-bo…`) nor a word of the help."""
    from typer import rich_utils

    monkeypatch.setattr(rich_utils, "MAX_WIDTH", 80)  # typer reads TERMINAL_WIDTH once, at its first help
    r = runner.invoke(app, [name, "--help"], env={"COLUMNS": "80", "TERMINAL_WIDTH": "80"})
    assert r.exit_code == 0, r.output
    assert "…" not in r.output
    assert max(len(line) for line in r.output.splitlines()) <= 80
    shown = set(re.findall(r"--[a-z0-9][a-z0-9-]*", r.output))
    flags = {o for p in load_command(name).params for o in (*p.opts, *p.secondary_opts) if o.startswith("--")}
    assert flags <= shown, f"{name}: flags not shown whole: {sorted(flags - shown)}"
