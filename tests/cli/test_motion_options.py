"""The options drive-poses and capture share come from one declaration: same flags, help, defaults, panels."""

from __future__ import annotations

import dataclasses
import typing

import pytest

from exocal.cli.app import load_command
from exocal.cli.commands import driver_options as do
from exocal.cli.commands import motion_options as mo
from exocal.errors import ExocalError
from exocal.geometry import kinematics

SHARED_PANELS = {mo.ROBOT, mo.MOTION, mo.SIM, None}


def _declared(group: type) -> dict[str, tuple[str, str | None, object]]:
    """flag -> (help, panel, default) of every field of an option group."""
    hints = typing.get_type_hints(group, include_extras=True)
    out = {}
    for f in dataclasses.fields(group):
        info = typing.get_args(hints[f.name])[1]
        flag = info.default  # typer.Option("--flag", ...): in Annotated its first name is the default's place
        out[flag] = (info.help, info.rich_help_panel, f.default)
    return out


@pytest.mark.parametrize("group", [mo.MotionOptions, do.DriverOptions])
def test_drive_poses_and_capture_show_every_shared_option_alike(group: type) -> None:
    declared = _declared(group)
    assert {panel for _help, panel, _default in declared.values()} <= SHARED_PANELS
    for command in ("drive-poses", "capture"):
        params = {p.opts[0]: p for p in load_command(command).params}
        for flag, (text, panel, default) in declared.items():
            assert flag in params, f"{command} lacks {flag}"
            assert params[flag].help == text, f"{command} {flag}: help differs"
            assert getattr(params[flag], "rich_help_panel", None) == panel, f"{command} {flag}: panel differs"
            assert params[flag].default == default, f"{command} {flag}: default differs"


def test_motion_options_cover_motion_sim_link_and_robot_model() -> None:
    assert len(_declared(mo.MotionOptions)) >= 20
    assert set(_declared(do.DriverOptions)) == {"--driver", "--action", "--action-protocol"}


def test_drive_settings_follow_the_options_and_compress_with_the_time_scale() -> None:
    s = mo.MotionOptions(duration=2.0, max_velocity=0.2, rate=50.0, settle_tol=0.001).drive_settings()
    assert (s.min_duration_s, s.max_velocity_rad_s, s.rate_hz, s.settle_tol_rad) == (2.0, 0.2, 50.0, 0.001)
    assert s.still_tol_rad == 0.0005
    fast = mo.MotionOptions(sim=True, time_scale=4.0).drive_settings()
    assert fast.max_velocity_rad_s == 4 * mo.MotionOptions().drive_settings().max_velocity_rad_s
    with pytest.raises(ExocalError, match="--time-scale 4 applies to the simulated robot only: add --sim"):
        mo.MotionOptions(time_scale=4.0).drive_settings()


def test_link_config_uses_the_model_joint_names_unless_told_and_checks_stale_s() -> None:
    panda = kinematics.panda()
    cfg = mo.MotionOptions(host="arm", port=9191, timeout=2.0, namespace="/left").link_config(panda)
    assert (cfg.host, cfg.port, cfg.timeout_s, cfg.namespace) == ("arm", 9191, 2.0, "/left")
    assert tuple(cfg.joint_names) == tuple(panda.joint_names)
    assert mo.MotionOptions(joint_names="fr3").link_config(panda).joint_names[0].startswith("fr3_")
    with pytest.raises(ExocalError, match="--stale-s: expected a positive number of seconds, got 0"):
        mo.MotionOptions(stale_s=0.0).link_config(panda)
