"""The detection pool's processes: how many, and where they come from (imports only the standard library,
so a command can start the pool's server before it imports OpenCV, numpy or the schema)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import multiprocessing.context

#: the most workers ``workers=0`` (one per core) starts
MAX_AUTO_WORKERS = 8
#: ``workers=0`` detects on threads of this process on up to this many cores, in processes beyond. A
#: thread starts at no cost, and ~2/3 of a frame's detection CPU (reading the PNG, detectMarkers, OpenCV's
#: and numpy's large loops) runs outside the GIL, so two threads keep two cores busy; a process pool
#: costs ~0.5 s of CPU to start (its fork server imports numpy, OpenCV and the schema) but is not capped
#: by the GIL on more cores. Measured on the ABB capture: docs/benchmarks.md, "Real solve vs OpenCV".
THREADS_UP_TO_CORES = 2


def default_workers() -> int:
    """One worker per core this process may run on, at most :data:`MAX_AUTO_WORKERS`."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        n = os.cpu_count() or 1
    return max(1, min(n, MAX_AUTO_WORKERS))


def pool_plan(workers: int) -> tuple[str, int]:
    """("none" | "threads" | "processes", how many) that ``workers`` asks for (0: one per core, 1: none,
    n > 1: n processes); ``workers`` >= 0."""
    if workers == 1:
        return "none", 1
    if workers > 1:
        return "processes", workers
    n = default_workers()
    if n <= 1:
        return "none", 1
    return ("threads" if n <= THREADS_UP_TO_CORES else "processes"), n


def pool_context(preload: list[str]) -> multiprocessing.context.BaseContext:
    """Workers from a clean server process, not forked from this one: a fork copies OpenCV's (and
    MuJoCo's) thread pools in whatever state they are, and a worker can hang on a lock held by a
    thread that the fork did not copy. The server imports ``preload`` once (when it starts: a server that
    runs already keeps its modules); each worker forks from it."""
    import multiprocessing  # here: a command that plans no process pool never imports it

    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(preload)
        return ctx
    return multiprocessing.get_context("spawn")


def prestart_workers(workers: int = 0, preload: Sequence[str] = ()) -> None:
    """Start the pool's fork server now, so that it imports the detector (and ``preload``) while this
    process still loads its inputs; the pool of :func:`exocal.vision.batch.start_detection` then forks
    its workers at once.

    Does nothing when ``workers`` asks for no process pool (:func:`pool_plan`), or where processes spawn.
    """
    if pool_plan(workers)[0] != "processes":
        return
    import multiprocessing

    if "forkserver" not in multiprocessing.get_all_start_methods():
        return
    from multiprocessing import forkserver

    pool_context(["exocal.vision.detect", *preload])
    forkserver.ensure_running()  # spawns the server and returns; it imports while we go on
