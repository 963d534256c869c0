"""Small independent tasks shared between this process and one child forked from it (a second core).

The model selection's fold fits are small GIL-bound numpy work: threads only take turns, and a
``multiprocessing`` pool costs ~0.5 s of imports. :class:`ForkPool` forks this process once, at its
first :meth:`~ForkPool.submit`: the child inherits every module and the data ``work`` closes over
(copy-on-write), receives pickled tasks over a pipe, runs ``work(task)`` and sends back the pickled
result (or exception). The caller asks for results with :meth:`~ForkPool.result`; while it waits it
runs tasks not yet handed to the child itself, so both cores work and nothing waits for a slow child.

A result is what ``work(task)`` returns here: float64 arrays pickle bit for bit, and the child runs the
same code on the same inputs. Whatever goes wrong with the child -- no ``os.fork``, other threads alive
(a fork copies only the calling thread; a lock another one holds would stay locked in the child), one
core, a failed fork or pipe, a task or result that does not pickle, a child that dies -- the task runs
here instead, so the results never depend on it. ``work`` must not use libraries whose state does not
survive a fork (OpenCV's thread pool): numpy only. Tasks and results should be small (a few kB: they
cross a pipe). Standard library only.
"""

from __future__ import annotations

import contextlib
import gc
import os
import pickle
import select
import signal
import struct
import threading
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any, Generic, TypeVar

T = TypeVar("T")
R = TypeVar("R")

#: Off: every task runs in the calling process (tests compare both ways).
ENABLED = True
#: Tasks handed to the child ahead of its need (it is never idle while the caller fits something else).
DEPTH = 4
#: One message: ticket, status (below), payload length [bytes]; the pickled payload follows.
_HEADER = struct.Struct("<qqq")
_OK, _RAISED, _HERE = 0, 1, 2  # returned / raised (payload: the exception) / run it in the parent


def can_fork() -> bool:
    """True where forking is safe and useful: ``os.fork`` exists, only this thread runs, two cores or more."""
    return ENABLED and hasattr(os, "fork") and threading.active_count() == 1 and cores() > 1


def cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


class ForkPool(Generic[T, R]):
    """``work(task)`` for each submitted task, in a forked child or here (see the module text); a context
    manager (closing stops and reaps the child)."""

    def __init__(self, work: Callable[[T], R], depth: int | None = None) -> None:
        self._work, self._depth = work, DEPTH if depth is None else depth
        self._tasks: dict[int, T] = {}
        self._waiting: deque[int] = deque()  # submitted, not handed out
        self._in_child: deque[int] = deque()  # handed to the child, in its order
        self._done: dict[int, tuple[bool, Any]] = {}  # ticket -> (returned, value or exception)
        self._next = 0
        self._tried = False
        self.pid: int | None = None  # the child's process id while it runs
        self._to_child = self._from_child = -1

    def submit(self, task: T) -> int:
        """Queue ``task``; its ticket for :meth:`result`. The first submit forks the child (where it can)."""
        if not self._tried:
            self._tried = True
            self._start()
        t = self._next
        self._next += 1
        self._tasks[t] = task
        self._waiting.append(t)
        self._receive(block=False)
        self._feed()
        return t

    def result(self, ticket: int) -> R:
        """``work(task)`` of the ticket's task: its value, or the exception it raised is raised here."""
        if ticket not in self._tasks:
            raise KeyError(f"ticket {ticket}: not submitted, or its result was taken or discarded")
        while ticket not in self._done:
            if ticket in self._waiting:  # not handed out: run it now
                self._waiting.remove(ticket)
                self._run_here(ticket)
            elif self._waiting:  # the child has it: do another one meanwhile (the last: the child goes on in order)
                self._run_here(self._waiting.pop())
            else:
                self._receive(block=True)
            self._receive(block=False)
            self._feed()
        returned, value = self._done.pop(ticket)
        del self._tasks[ticket]
        if returned:
            return value  # type: ignore[no-any-return]
        raise value

    def discard(self, tickets: Iterable[int]) -> None:
        """Drop tasks whose results are no longer wanted (not run if not handed out yet)."""
        for t in tickets:
            if t in self._waiting:
                self._waiting.remove(t)
            self._tasks.pop(t, None)
            self._done.pop(t, None)

    def close(self) -> None:
        """Stop the child (killed if it still has work) and reap it; tasks still to come run here."""
        pid, self.pid = self.pid, None
        if pid is not None and self._in_child:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        for fd in (self._to_child, self._from_child):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._to_child = self._from_child = -1
        if pid is not None:  # the child leaves at the end of its task pipe, or was killed
            with contextlib.suppress(ChildProcessError):
                os.waitpid(pid, 0)
        self._waiting.extendleft(reversed(self._in_child))
        self._in_child.clear()

    def __enter__(self) -> ForkPool[T, R]:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def _start(self) -> None:
        if not can_fork():
            return
        fds: list[int] = []
        try:
            task_r, task_w = os.pipe()
            fds += [task_r, task_w]
            res_r, res_w = os.pipe()
            fds += [res_r, res_w]
            pid = os.fork()
        except OSError:  # no descriptors or no process to spare: everything runs here
            for fd in fds:
                os.close(fd)
            return
        if pid == 0:  # the child: serve tasks, then leave without the parent's exit handlers or buffers
            code = 0
            try:
                os.close(task_w)
                os.close(res_r)
                _serve(self._work, task_r, res_w)
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        os.close(task_r)
        os.close(res_w)
        self.pid, self._to_child, self._from_child = pid, task_w, res_r

    def _feed(self) -> None:
        while self.pid is not None and self._waiting and len(self._in_child) < self._depth:
            t = self._waiting.popleft()
            try:
                payload = pickle.dumps(self._tasks[t], protocol=pickle.HIGHEST_PROTOCOL)
            except Exception:  # not picklable: it runs here
                self._run_here(t)
                continue
            try:
                _write(self._to_child, _HEADER.pack(t, _OK, len(payload)) + payload)
            except OSError:  # the child is gone
                self._waiting.appendleft(t)
                self.close()
                return
            self._in_child.append(t)

    def _receive(self, block: bool) -> None:
        """Take the child's finished results (waiting for one when ``block``); a dead child's tasks run here."""
        while self.pid is not None and self._in_child:
            if not block and not select.select([self._from_child], [], [], 0)[0]:
                return
            block = False
            try:
                head = _read(self._from_child, _HEADER.size)
                t, status, n = _HEADER.unpack(head) if head is not None else (-1, _HERE, 0)
                payload = _read(self._from_child, n) if head is not None else None
            except OSError:
                payload = None
            if payload is None or t != self._in_child[0]:  # dead, or out of step: stop it, the rest runs here
                self.close()
                return
            self._in_child.popleft()
            if t not in self._tasks:  # discarded meanwhile
                continue
            if status == _HERE:
                self._run_here(t)
                continue
            try:
                value = pickle.loads(payload)
            except Exception:
                self._run_here(t)
                continue
            if status == _RAISED and not isinstance(value, Exception):
                self._run_here(t)
            else:
                self._done[t] = (status == _OK, value)

    def _run_here(self, t: int) -> None:
        try:
            self._done[t] = (True, self._work(self._tasks[t]))
        except Exception as exc:
            self._done[t] = (False, exc)


def _serve(work: Callable[[Any], Any], task_r: int, res_w: int) -> None:
    gc.disable()  # a collection would touch (and so copy) every page inherited from the parent
    while True:
        head = _read(task_r, _HEADER.size)
        if head is None:  # the parent closed the pipe: done
            return
        t, _, n = _HEADER.unpack(head)
        payload = _read(task_r, n)
        if payload is None:
            return
        try:
            status, value = _OK, work(pickle.loads(payload))
        except Exception as exc:
            status, value = _RAISED, exc
        try:
            out = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # the parent runs the task itself
            status, out = _HERE, b""
        _write(res_w, _HEADER.pack(t, status, len(out)) + out)


def _write(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _read(fd: int, n: int) -> bytes | None:
    """Exactly ``n`` bytes, or None at the end of the pipe."""
    parts: list[bytes] = []
    while n > 0:
        chunk = os.read(fd, n)
        if not chunk:
            return None
        parts.append(chunk)
        n -= len(chunk)
    return b"".join(parts)
