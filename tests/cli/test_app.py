"""The root command group: commands load lazily, the listing matches the commands, --help stays light."""

from __future__ import annotations

import subprocess
import sys

import pytest
import typer
from typer.testing import CliRunner

from exocal.cli.app import COMMANDS, app, load_command

HEAVY = ("numpy", "cv2", "scipy", "mujoco", "roslibpy", "matplotlib", "pydantic", "exocal.schema")


def test_listing_matches_each_commands_own_help() -> None:
    for name, (_module, short) in COMMANDS.items():
        cmd = load_command(name)
        assert cmd.name == name
        assert cmd.get_short_help_str(limit=300) == short, name


def test_help_lists_every_command_and_a_command_runs() -> None:
    res = CliRunner().invoke(app, ["--help"])
    assert res.exit_code == 0
    for name in COMMANDS:
        assert name in res.output
    res = CliRunner().invoke(app, ["solve", "--help"])
    assert res.exit_code == 0 and "--out" in res.output
    res = CliRunner().invoke(app, ["no-such-command"])
    assert res.exit_code != 0 and "No such command" in res.output


def test_help_imports_no_heavy_module() -> None:
    code = (
        "import sys\nfrom exocal.cli.app import main\nsys.argv=['exocal','--help']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_commands_table_names_modules_with_register() -> None:
    for name in COMMANDS:
        assert isinstance(load_command(name), typer.core.TyperCommand), name


def test_main_runs_the_app_with_the_cli_collector_settings_and_freezes_at_exit(monkeypatch: pytest.MonkeyPatch) -> None:
    import gc

    import exocal.cli.app as app_module

    seen: list[tuple[int, int, int]] = []

    def fake_app() -> None:
        seen.append(gc.get_threshold())
        raise SystemExit(3)

    monkeypatch.setattr(app_module, "app", fake_app)
    before = gc.get_threshold()
    try:
        with pytest.raises(SystemExit) as exc:
            app_module.main()
        assert exc.value.code == 3  # the command's exit code passes through
        assert seen == [app_module.GC_THRESHOLDS]
        assert gc.get_freeze_count() > 0  # frozen on the way out, whatever the command did
    finally:
        gc.unfreeze()
        gc.set_threshold(*before)
