"""The detection pool's processes: how many, and where they come from (imports only the standard library,
so a command can start the pool's server before it imports OpenCV, numpy or the schema)."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Sequence

#: the most worker processes ``workers=0`` (one per core) starts
MAX_AUTO_WORKERS = 8


def default_workers() -> int:
    """One worker per core this process may run on, at most :data:`MAX_AUTO_WORKERS`."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        n = os.cpu_count() or 1
    return max(1, min(n, MAX_AUTO_WORKERS))


def pool_context(preload: list[str]) -> multiprocessing.context.BaseContext:
    """Workers from a clean server process, not forked from this one: a fork copies OpenCV's (and
    MuJoCo's) thread pools in whatever state they are, and a worker can hang on a lock held by a
    thread that the fork did not copy. The server imports ``preload`` once (when it starts: a server that
    runs already keeps its modules); each worker forks from it."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(preload)
        return ctx
    return multiprocessing.get_context("spawn")


def prestart_workers(workers: int = 0, preload: Sequence[str] = ()) -> None:
    """Start the pool's fork server now, so that it imports the detector (and ``preload``) while this
    process still loads its inputs; the pool of :func:`exocal.vision.batch.start_detection` then forks
    its workers at once.

    Does nothing when ``workers`` means no pool (1, or one core), or where processes spawn instead.
    """
    if (default_workers() if workers == 0 else workers) <= 1:
        return
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return
    from multiprocessing import forkserver

    pool_context(["exocal.vision.detect", *preload])
    forkserver.ensure_running()  # spawns the server and returns; it imports while we go on
