import os
import sys

import pytest
import render_cache

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


def _install_render_cache() -> None:
    """Share identical MuJoCo renders across the session (tests/render_cache.py), once the sim is imported:
    conftest itself imports no mujoco, so the fast subset and the import checks see no extra import."""
    scene = sys.modules.get("exocal.sim.scene")
    if scene is not None:
        render_cache.install(scene)


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    _install_render_cache()


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_call(item: pytest.Item) -> None:
    _install_render_cache()


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    c = render_cache.CACHE
    if c.hits or c.misses:
        terminalreporter.write_line(f"render cache ({render_cache.mode()}): {c.hits} hits, {c.misses} misses")
