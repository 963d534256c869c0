"""Shared by the `exocal solve` CLI tests (tests/cli/test_solve*.py): the capture size, checks and helpers."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

N_FRAMES = 12
runner = CliRunner()


def one_line_error(res: object, *parts: str) -> str:
    assert res.exit_code == 1, res.output  # type: ignore[attr-defined]
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]  # type: ignore[attr-defined]
    err = [ln for ln in lines if ln.startswith("error:")]
    assert len(err) == 1, res.output  # type: ignore[attr-defined]
    for p in parts:
        assert p in err[0], err[0]
    return err[0]


def copy_capture(capture: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "capture"
    shutil.copytree(capture, dst)
    return dst


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes); {} when it does not exist."""
    if not folder.is_dir():
        return {}
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def no_solve(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail loudly if the command gets as far as loading or solving the capture."""
    import exocal.cli.commands.solve_run as solve_run
    import exocal.cli.commands.solve_sim as solve_sim
    import exocal.cli.commands.solve_start as solve_start

    def boom(*_a: object, **_k: object) -> int:
        raise AssertionError("the solve ran although --out was unusable")

    monkeypatch.setattr(solve_start, "start_solve", boom)  # the command's first step of the solve
    monkeypatch.setattr(solve_run, "run_solve", boom)
    monkeypatch.setattr(solve_sim, "simulate_capture", boom)
