"""The options drive-poses and capture share come from one module: same flags, same help, same panels."""

from __future__ import annotations

import typing

from exocal.cli.app import load_command
from exocal.cli.commands import motion_options as mo

SHARED_PANELS = {mo.ROBOT, mo.MOTION, mo.SIM}


def _declared() -> dict[str, tuple[str, str | None]]:
    """flag -> (help, panel) of every option alias declared in motion_options."""
    out = {}
    for name in dir(mo):
        alias = getattr(mo, name)
        if typing.get_origin(alias) is typing.Annotated:
            info = typing.get_args(alias)[1]
            flag = info.param_decls[0] if info.param_decls else info.default  # typer.Option("--flag", ...)
            out[flag] = (info.help, info.rich_help_panel)
    return out


def test_drive_poses_and_capture_show_every_shared_option_alike() -> None:
    declared = _declared()
    assert len(declared) >= 15 and {panel for _help, panel in declared.values()} <= SHARED_PANELS
    for command in ("drive-poses", "capture"):
        params = {p.opts[0]: p for p in load_command(command).params}
        for flag, (text, panel) in declared.items():
            assert flag in params, f"{command} lacks {flag}"
            assert params[flag].help == text, f"{command} {flag}: help differs"
            assert getattr(params[flag], "rich_help_panel", None) == panel, f"{command} {flag}: panel differs"
