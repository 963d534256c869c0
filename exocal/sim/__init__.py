"""MuJoCo simulation adapters (the only package that imports mujoco).

Import this package only from commands or adapters; it sets ``MUJOCO_GL=egl``
(when unset) before mujoco is imported.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


def render_failures() -> tuple[type[BaseException], ...]:
    """What an offscreen render raises on a machine that cannot render (no EGL or display, a bad
    ``MUJOCO_GL``): mujoco's own FatalError, and the import and OS errors of loading a GL platform."""
    failures: tuple[type[BaseException], ...] = (ImportError, OSError, RuntimeError)
    try:
        import mujoco
    except failures:
        return failures
    return (*failures, mujoco.FatalError)
