"""MuJoCo simulation adapters (the only package that imports mujoco).

Import this package only from commands or adapters; it sets ``MUJOCO_GL=egl``
(when unset) before mujoco is imported.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
