"""A test-session cache of MuJoCo renders: the same scene in the same state is drawn once per session.

Several tests render identical frames (e.g. `solve --sim` and the example-pose checks both draw the 20
example poses of the default scene at 1080p; the capture tests start from the same settled poses). The
cache wraps ``RobotScene._draw`` (installed by tests/conftest.py once exocal.sim.scene is imported) and
returns a copy of the earlier image when the render's whole input is bit-identical: every numeric array
and visual setting of the model (the 69 MB board texture hashed once per model, as it is uploaded once
per renderer), every array of the data (poses of bodies, geoms, cameras, lights), the camera id, the
image size, the board flag and the segmentation flag. A miss calls the real ``_draw``. The renderer is
deterministic (``EXOCAL_TEST_RENDER_CACHE=verify`` renders every hit again and fails on any difference;
``=0`` turns the cache off).
"""

from __future__ import annotations

import hashlib
import inspect
import os
import threading
import weakref
from collections import OrderedDict
from typing import Any

import numpy as np

MAX_BYTES = 512 * 2**20  # ~85 frames at 1080p, least recently used dropped first
_BIG_MODEL_ARRAYS = ("tex_data",)


def mode() -> str:
    """ "on" (default), "verify" (render hits too and compare) or "off" (EXOCAL_TEST_RENDER_CACHE=0)."""
    v = os.environ.get("EXOCAL_TEST_RENDER_CACHE", "1").strip().lower()
    return "off" if v in ("0", "off", "no", "false") else "verify" if v == "verify" else "on"


def _arrays(obj: Any, skip: tuple[str, ...] = ()) -> list[tuple[str, np.ndarray]]:
    out = []
    for name in sorted(dir(obj)):
        if name.startswith("_") or name in skip:
            continue
        try:
            v = getattr(obj, name)
        except Exception:  # some attributes are not readable on every build
            continue
        if isinstance(v, np.ndarray):
            out.append((name, v))
    return out


def _struct(h: Any, obj: Any, depth: int = 0) -> None:
    """Hash the numbers and arrays of a MuJoCo settings struct (model.vis, model.stat), recursively."""
    for name in sorted(dir(obj)):
        if name.startswith("_") or name[0].isupper():  # the capitalised names are the struct types
            continue
        v = getattr(obj, name)
        if isinstance(v, np.ndarray):
            h.update(name.encode() + np.ascontiguousarray(v).tobytes())
        elif isinstance(v, (int, float, bool, str)):
            h.update(f"{name}={v!r};".encode())
        elif depth < 2 and not callable(v):
            _struct(h, v, depth + 1)


class RenderCache:
    def __init__(self, max_bytes: int = MAX_BYTES) -> None:
        self.max_bytes = max_bytes
        self._images: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self._bytes = 0
        self._static: weakref.WeakKeyDictionary[Any, bytes] = weakref.WeakKeyDictionary()
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def key(self, scene: Any, args: dict[str, Any]) -> bytes:
        """The digest of everything a ``_draw(**args)`` of ``scene`` draws from."""
        m, d = scene.model, scene.data
        with self._lock:
            static = self._static.get(m)
        if static is None:
            hs = hashlib.sha1()
            for name in _BIG_MODEL_ARRAYS:
                hs.update(name.encode() + np.ascontiguousarray(getattr(m, name)).tobytes())
            static = hs.digest()
            with self._lock:
                self._static[m] = static
        h = hashlib.sha1(static)
        for name, a in _arrays(m, _BIG_MODEL_ARRAYS):
            h.update(name.encode() + str(a.dtype).encode() + str(a.shape).encode() + np.ascontiguousarray(a).tobytes())
        _struct(h, m.vis)
        _struct(h, m.stat)
        for name, a in _arrays(d):
            h.update(name.encode() + str(a.shape).encode() + np.ascontiguousarray(a).tobytes())
        for name in sorted(args):  # the camera id, the image size, the board and segmentation flags, ...
            v = args[name]
            raw = np.ascontiguousarray(v).tobytes() if isinstance(v, np.ndarray) else repr(v).encode()
            h.update(name.encode() + raw)
        return h.digest()

    def get(self, key: bytes) -> np.ndarray | None:
        with self._lock:
            img = self._images.get(key)
            if img is None:
                self.misses += 1
                return None
            self._images.move_to_end(key)
            self.hits += 1
            return img.copy()

    def put(self, key: bytes, img: np.ndarray) -> None:
        with self._lock:
            if key in self._images or img.nbytes > self.max_bytes:
                return
            self._images[key] = img.copy()
            self._bytes += img.nbytes
            while self._bytes > self.max_bytes:
                _, old = self._images.popitem(last=False)
                self._bytes -= old.nbytes


CACHE = RenderCache()


def install(scene_module: Any) -> None:
    """Wrap ``scene_module.RobotScene._draw`` with :data:`CACHE` (once; a no-op when the cache is off)."""
    cls = scene_module.RobotScene
    how = mode()
    if how == "off" or getattr(cls._draw, "_render_cache", False):
        return
    draw = cls._draw
    signature = inspect.signature(draw)

    def cached_draw(self: Any, *args: Any, **kwargs: Any) -> np.ndarray:
        bound = signature.bind(self, *args, **kwargs)
        bound.apply_defaults()
        key = CACHE.key(self, {k: v for k, v in bound.arguments.items() if k != "self"})
        img = CACHE.get(key)
        if img is not None and how != "verify":
            return img
        fresh = draw(self, *args, **kwargs)
        if img is not None and not np.array_equal(img, fresh):
            raise AssertionError("render cache: a cached render differs from a fresh one of the same input")
        CACHE.put(key, fresh)
        return fresh

    cached_draw._render_cache = True  # type: ignore[attr-defined]
    cls._draw = cached_draw
