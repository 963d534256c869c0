"""Work `exocal solve CAPTURE` can begin before typer, pydantic and the schema are imported.

:func:`prefetch_for_argv` reads the command line the way the solve command will (only to find the
capture folder and ``--workers``); when the frames are going to be detected on this process's threads
it starts :mod:`exocal.files.frame_prefetch` on the frames capture.json lists: a child process reads and
inflates them on the second core during the ~0.3 s of imports. It only ever guesses ahead: anything it
does not recognise (another command, ``--sim``, ``--help``, an unknown option, an unreadable
capture.json) starts nothing, and the command itself parses, loads and checks everything as before (a
frame never taken is simply unused).

Imports only the standard library (and the standard-library-only modules it names).
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from exocal.files import frame_prefetch
from exocal.vision.pool import pool_plan

#: `exocal solve`'s options that take a value (tests/cli/test_early_start.py checks them against the command)
SOLVE_VALUE_OPTIONS = frozenset(
    {
        "--out",
        "--poses",
        "--seed",
        "--board",
        "--noise-px",
        "--sensor-noise",
        "--dist-model",
        "--fk-prior",
        "--board-scale",
        "--use-frames",
        "--holdout",
        "--min-corners",
        "--corner-refine",
        "--workers",
    }
)
#: its flags, except --sim and --help (after which nothing is started)
SOLVE_FLAGS = frozenset(
    {
        "--fix-intrinsics",
        "--refine-intrinsics",
        "--assume-exact-board",
        "--estimate-board-scale",
        "--fk-errors",
        "--rigid-robot",
        "--force",
    }
)


#: environment variables OpenBLAS reads its thread count from, in its order of precedence
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def single_threaded_blas(environ: dict[str, str] | os._Environ[str] = os.environ) -> bool:
    """Ask numpy's OpenBLAS for one thread (before numpy is imported), unless the user set a count; True if set.

    exocal's linear algebra is many small products (a few hundred rows by tens of unknowns), where
    OpenBLAS's extra threads only spin (``sched_yield``) between calls; on the 2-core machine they took
    ~0.2 s of CPU from the detection threads of a real `exocal solve`, which then ran ~5 % longer
    (docs/benchmarks.md, stop 14). A count the user gives in any of :data:`BLAS_THREAD_VARIABLES` is kept.
    """
    if any(name in environ for name in BLAS_THREAD_VARIABLES):
        return False
    environ["OPENBLAS_NUM_THREADS"] = "1"
    return True


#: glibc's mallopt parameters (malloc.h) and the values :func:`keep_freed_memory` sets
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD_BYTES = 32 * 2**20  # glibc's largest (64-bit): frames and their float maps stay on the heap
TRIM_THRESHOLD_BYTES = 256 * 2**20
#: environment variables with which a user tunes glibc's malloc (then nothing is changed)
MALLOC_VARIABLES = ("GLIBC_TUNABLES", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_")


def keep_freed_memory(environ: dict[str, str] | os._Environ[str] = os.environ) -> bool:
    """Let glibc's malloc reuse freed large blocks instead of mapping fresh pages for each; True if set.

    A frame, its grey copy and the edge fit's float maps are 2-8 MB each, above malloc's default
    (dynamic) mmap threshold: each was mapped anew and its pages zeroed by the kernel at first touch, then
    unmapped. With the threshold at glibc's maximum and a high trim threshold they are served from the
    heap again: a real `exocal solve` on 2 cores went from 0.31 to 0.23 s of system time and 1.10 to
    1.03 s wall (docs/benchmarks.md, stop 14); peak memory stayed flat (263 MB at 20, 100 and 500
    frames). Linux with glibc only; a user's own malloc settings are kept.
    """
    if not sys.platform.startswith("linux") or any(name in environ for name in MALLOC_VARIABLES):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(
        mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
    )


def solve_capture_and_workers(args: Sequence[str]) -> tuple[Path, int] | None:
    """(capture folder, --workers) of ``exocal solve`` arguments ``args`` (after the program name), or None
    when they are not a plain solve of one capture folder."""
    if not args or args[0] != "solve":
        return None
    capture: str | None = None
    workers = 0
    rest = list(args[1:])
    while rest:
        arg = rest.pop(0)
        name, eq, value = arg.partition("=")
        if name in SOLVE_VALUE_OPTIONS:
            if not eq:
                if not rest:
                    return None
                value = rest.pop(0)
            if name == "--workers":
                try:
                    workers = int(value)
                except ValueError:
                    return None
        elif arg in SOLVE_FLAGS:
            continue
        elif arg.startswith("-") or capture is not None:  # --sim, --help, an unknown option, two folders
            return None
        else:
            capture = arg
    if capture is None or workers < 0:
        return None
    return Path(capture), workers


def capture_frame_paths(capture: Path) -> list[Path] | None:
    """The frame images capture.json lists, as the capture loader joins them, or None if it cannot tell."""
    try:
        manifest = json.loads((capture / "capture.json").read_text(encoding="utf-8"))
        return [capture / str(frame["image"]) for frame in manifest["frames"]]
    except Exception:  # anything unexpected: the loader reports it properly later
        return None


def prefetch_for_argv(args: Sequence[str]) -> bool:
    """Start inflating the frames of ``exocal solve CAPTURE ...`` ahead when its detection will run on
    this process's threads (or in this thread); True if it started."""
    found = solve_capture_and_workers(args)
    if found is None:
        return False
    capture, workers = found
    if pool_plan(workers)[0] == "processes":  # each worker process reads its own frames
        return False
    paths = capture_frame_paths(capture)
    if not paths:
        return False
    return frame_prefetch.start(paths) is not None
