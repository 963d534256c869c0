"""Frames read and inflated ahead in a child process, while a command still imports its modules.

`exocal solve` spends its first ~0.3 s on one core importing typer, pydantic, numpy, the schema and
OpenCV before detection can start; the second core idles. Most of a frame's decoding -- reading the
file, checking it and ISA-L's inflate (which holds the GIL, so a thread would only take turns with the
imports) -- needs none of those modules. :func:`start` forks, while the process is still single-threaded
and has imported only the standard library, a child that runs
:func:`exocal.files.png_inflate.inflate_png` (the very function :func:`exocal.files.png_fast.read_png`
calls) on each frame in order and puts the inflated rows into a shared anonymous memory map; a pipe
says which frame sits where. :func:`exocal.files.capture_folder.read_gray` turns a frame taken from it
(:func:`take`) into the same pixels it would have decoded itself (numpy undoes the row filters there).

A frame the fast path does not take (not a simple PNG, unreadable, no ``isal``) or past the map's
``max_bytes`` is left to the reader, which raises its own error; so is every frame when the child
fails or is not started (no ``os.fork``, threads already running). This module imports only the
standard library (and ``isal``, when it starts).
"""

from __future__ import annotations

import atexit
import contextlib
import mmap
import os
import signal
import struct
import threading
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

from exocal.files.png_inflate import Inflated, inflate_module, inflate_png

#: the shared map's size [bytes]: inflated rows of ~22 RGB 1600x1200 frames; frames beyond are read normally
MAX_BYTES = 128 * 2**20
#: one pipe record: frame number (-1: the child is done), offset, width, height, channels, length (-1: none)
_RECORD = struct.Struct("<6q")
#: frees pages of a shared anonymous map (Linux); elsewhere a frame's pages stay until the map is closed
_REMOVE = getattr(mmap, "MADV_REMOVE", None)


def inflate_frame(path: Path | str, inflate: ModuleType) -> Inflated | None:
    """:func:`~exocal.files.png_inflate.inflate_png` of a ``.png`` frame (as the reader's fast path), or None."""
    if Path(path).suffix.lower() != ".png":
        return None
    try:
        return inflate_png(path, inflate)
    except OSError:  # missing or unreadable: OpenCV's path reports it
        return None


def _child(paths: Sequence[Path | str], inflate: ModuleType, mm: mmap.mmap, fd: int, max_bytes: int) -> None:
    offset = 0
    for i, path in enumerate(paths):
        try:
            inflated = inflate_frame(path, inflate)
        except Exception:
            inflated = None
        if inflated is None:
            os.write(fd, _RECORD.pack(i, 0, 0, 0, 0, -1))
            continue
        w, h, c, raw = inflated
        if offset + len(raw) > max_bytes:
            break
        mm[offset : offset + len(raw)] = raw
        os.write(fd, _RECORD.pack(i, offset, w, h, c, len(raw)))
        offset += -(-len(raw) // mmap.PAGESIZE) * mmap.PAGESIZE  # each frame on its own pages: freed one by one
    os.write(fd, _RECORD.pack(-1, 0, 0, 0, 0, -1))


class Prefetch:
    """The child inflating ``paths`` (forked by the constructor) and what it has sent so far."""

    def __init__(self, paths: Sequence[Path | str], inflate: ModuleType, max_bytes: int = MAX_BYTES) -> None:
        self._index = {_key(p): i for i, p in enumerate(paths)}
        self._mm = mmap.mmap(-1, max_bytes)  # anonymous and shared with the child
        self._lock = threading.Lock()  # one reader reads the pipe at a time
        self._sent: dict[int, tuple[int, int, int, int, int]] = {}  # frame -> (offset, w, h, c, length)
        self._taken: set[int] = set()
        try:
            read_fd, write_fd = os.pipe()
        except OSError:  # no file descriptors left
            self._mm.close()
            raise
        try:
            pid = os.fork()
        except OSError:  # no process to spare (EAGAIN, ENOMEM): no prefetch, nothing left open
            os.close(read_fd)
            os.close(write_fd)
            self._mm.close()
            raise
        if pid == 0:  # the child: inflate, report, and leave without running any of the parent's exit code
            code = 0
            try:
                os.close(read_fd)
                _child(paths, inflate, self._mm, write_fd, max_bytes)
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        os.close(write_fd)
        self._pid: int | None = pid
        self._pipe = os.fdopen(read_fd, "rb")
        self._done = False

    def take(self, path: Path | str) -> Inflated | None:
        """The frame's inflated rows (waiting for the child to reach it), or None: decode it yourself. A
        frame is handed out once."""
        i = self._index.get(_key(path))
        with self._lock:
            if i is None or i in self._taken:
                return None
            self._taken.add(i)
            while i not in self._sent and not self._done:
                self._receive()
            rec = self._sent.pop(i, None)
            out = None if rec is None or rec[4] < 0 or self._mm.closed else rec
            if len(self._taken) == len(self._index):  # the last frame: the child's end record follows
                while not self._done:
                    self._receive()
            if out is None:
                return None
            offset, w, h, c, n = out
            raw = self._mm[offset : offset + n]
            if _REMOVE is not None:  # give the frame's shared pages back: the copy is the reader's
                with contextlib.suppress(OSError):
                    self._mm.madvise(_REMOVE, offset, n)
            return w, h, c, raw

    def _receive(self) -> None:
        rec = self._pipe.read(_RECORD.size)
        if len(rec) < _RECORD.size:  # the child died: the readers decode the rest
            self._finish()
            return
        i, offset, w, h, c, n = _RECORD.unpack(rec)
        if i < 0:
            self._finish()
        else:
            self._sent[i] = (offset, w, h, c, n)

    def _finish(self) -> None:
        self._done = True
        self._pipe.close()
        self._reap(0)

    def _reap(self, flags: int) -> None:
        if self._pid is not None:
            with contextlib.suppress(ChildProcessError):
                os.waitpid(self._pid, flags)
            self._pid = None

    def close(self) -> None:
        """Stop the child (if it still runs) and drop the frames not taken."""
        with self._lock:
            if self._pid is not None and not self._done:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(self._pid, signal.SIGKILL)
                self._done = True
                self._pipe.close()
            self._reap(0)
            self._sent.clear()
            self._mm.close()


_active: Prefetch | None = None


def start(paths: Sequence[Path | str], max_bytes: int = MAX_BYTES, allow_threads: bool = False) -> Prefetch | None:
    """Start inflating ``paths`` ahead for :func:`take` (a running prefetch is stopped first); None (nothing
    started) where this process cannot fork safely: no ``os.fork``, or other threads running (a fork copies
    only the calling thread, and any lock another one holds stays locked in the child; ``allow_threads``:
    fork anyway, for tests -- the child runs only the standard library and ``isal``)."""
    global _active
    stop()
    if not hasattr(os, "fork") or (threading.active_count() > 1 and not allow_threads):
        return None
    inflate = inflate_module()  # imported here, not in the child
    if inflate is None:  # no ISA-L: the reader's fast path is off, nothing to do ahead
        return None
    try:
        _active = Prefetch(paths, inflate, max_bytes)
    except OSError:  # no memory map, pipe or child to be had: the reader decodes every frame itself
        return None
    return _active


def stop() -> None:
    """Stop the prefetch (its child and the frames not taken)."""
    global _active
    if _active is not None:
        _active.close()
    _active = None


atexit.register(stop)  # a command that stops early does not leave the child running


def take(path: Path | str) -> Inflated | None:
    """The prefetched inflated rows of ``path`` (see :meth:`Prefetch.take`), or None: decode it yourself."""
    active = _active
    return None if active is None else active.take(path)


def _key(path: Path | str) -> str:
    return os.path.abspath(os.fspath(path))
