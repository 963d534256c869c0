"""Fixtures of the `exocal solve` CLI tests: one synthetic capture, and one solve of it, per test module."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import synth
from solve_cli import N_FRAMES, runner

from exocal.cli.app import app


@pytest.fixture(scope="module")
def capture(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("cli_solve") / "capture"
    synth.write_capture(folder, synth.make_scene(np.random.default_rng(0), N_FRAMES), with_K=True)
    return folder


@pytest.fixture(scope="module")
def solved(capture: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("cli_solve_out") / "out"
    res = runner.invoke(app, ["solve", str(capture), "--out", str(out)])
    return out, res
