"""Small independent tasks shared between this process and one child forked from it (a second core).

The model selection's fold fits are small GIL-bound numpy work: threads only take turns, and a
``multiprocessing`` pool costs ~0.5 s of imports. :class:`ForkPool` forks this process at its first
:meth:`~ForkPool.submit`: the child inherits every module and the data ``work`` closes over
(copy-on-write). Each task goes to the child pickled over a pipe, its ticket onto a queue (a second pipe
of 8-byte records) that both processes take from: the child whenever it is free, the caller while it
waits in :meth:`~ForkPool.result` for a task the child has. The child sends back the pickled result (or
exception) of ``work(task)``. So the caller goes on (e.g. with the next candidate's fit) while the child
works. While it writes a task, the caller also takes the child's results, so neither waits for the other
however large the tasks and results.

A result is what ``work(task)`` returns here: float64 arrays pickle bit for bit, and the child runs the
same code on the same inputs. Whatever goes wrong -- no ``os.fork``, other threads alive (a fork copies
only the calling thread; a lock another one holds would stay locked in the child), no free core, a failed
fork or pipe, a task or result that does not pickle, a child that dies -- the task runs here instead.
``work`` must use numpy only, not libraries whose state a fork breaks (OpenCV's thread pool); tasks and
results should be small (they cross a pipe: a fit's result is tens of kB). Standard library only.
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
from collections.abc import Callable, Iterable
from typing import Any, Generic, TypeVar

T = TypeVar("T")
R = TypeVar("R")

#: Off: every task runs in the calling process (tests compare both ways).
ENABLED = True
#: The system's load: its fourth field is runnable tasks / all tasks (Linux); this process's threads.
LOADAVG = "/proc/loadavg"
TASKS = "/proc/self/task"
#: One message: ticket, status (below), payload length [bytes]; the pickled payload follows.
_HEADER = struct.Struct("<qqq")
_OK, _RAISED, _HERE = 0, 1, 2  # returned / raised (payload: the exception) / run it in the parent
#: One record of the queue pipe: a ticket whose task is up for grabs (one atomic write and read).
_TICKET = struct.Struct("<q")


def can_fork() -> bool:
    """True where forking is safe and useful: ``os.fork`` exists, only this thread runs, a core is free."""
    return ENABLED and hasattr(os, "fork") and other_threads() == 0 and free_cores() > 0


def other_threads() -> int:
    """Threads of this process besides the calling one."""
    return threading.active_count() - 1


def free_cores() -> int:
    """Cores free right now: this process's, but for this one and the runnable threads of other processes
    (``/proc/loadavg``; its count has ours too, e.g. a spinning BLAS worker, which a fork stops). On a busy
    machine the child would only take turns with this process or others, and add its start-up."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    try:
        with open(LOADAVG, "rb") as f:
            running = int(f.read().split()[3].split(b"/")[0])
    except (OSError, ValueError, IndexError):
        running = 1
    return cores - 1 - max(running - _own_running(), 0)


def _own_running() -> int:
    """Runnable threads of this process (at least the calling one)."""
    n = 0
    for task in os.listdir(TASKS) if os.path.isdir(TASKS) else ():
        try:
            with open(os.path.join(TASKS, task, "stat"), "rb") as f:
                n += f.read().rsplit(b")", 1)[1].split()[0] == b"R"
        except (OSError, IndexError):
            continue
    return max(n, 1)


class ForkPool(Generic[T, R]):
    """``work(task)`` of each submitted task, in a forked child or here; closing kills and reaps the child."""

    def __init__(self, work: Callable[[T], R]) -> None:
        self._work = work
        self._tasks: dict[int, T] = {}  # submitted, result not taken
        self._done: dict[int, tuple[bool, Any]] = {}  # ticket -> (returned, value or exception)
        self._here: set[int] = set()  # to run here whatever the child does (it could not take them)
        self._next = 0
        self._tried = False
        self.pid: int | None = None  # the child's process id while it runs
        self._fds: dict[str, int] = {}  # the parent's ends: "tasks" and "queue" (written), "results" (read)

    def submit(self, task: T) -> int:
        """Queue ``task``; its ticket for :meth:`result`. The first submit forks the child (where it can)."""
        if not self._tried:
            self._tried = True
            self._start()
        t = self._next
        self._next += 1
        self._tasks[t] = task
        if self.pid is None:
            return t
        try:
            payload = pickle.dumps(task, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # not picklable: it runs here
            self._here.add(t)
            return t
        try:  # the task first, then its ticket on the queue that both processes take from
            self._send("tasks", _HEADER.pack(t, _OK, len(payload)) + payload)
            self._send("queue", _TICKET.pack(t))
        except OSError:  # the child is gone: its tasks (and this one) run here
            self.close()
        return t

    def _send(self, name: str, data: bytes) -> None:
        """Write ``data`` to the child's pipe ``name``, taking its results meanwhile: a child blocked on a
        full results pipe reads no tasks, so waiting for room without reading would wait for ever."""
        view = memoryview(data)
        while view:
            if self.pid is None:
                raise OSError("the forked child is gone")
            fd, results = self._fds[name], self._fds["results"]
            poll = select.poll()
            poll.register(fd, select.POLLOUT)
            poll.register(results, select.POLLIN)
            events = dict(poll.poll(None))
            if events.get(results, 0):  # a result (or the child's end): make room for its next one
                self._receive(block=False)
                continue
            with contextlib.suppress(BlockingIOError):  # the pipe is non-blocking: it takes what fits
                view = view[os.write(fd, view) :]

    def result(self, ticket: int) -> R:
        """``work(task)`` of the ticket's task: its value, or the exception it raised is raised here. While
        the child has it, this process takes the next queued tasks itself."""
        if ticket not in self._tasks:
            raise KeyError(f"ticket {ticket}: not submitted, or its result was taken or discarded")
        while ticket not in self._done:
            if self.pid is None or ticket in self._here:
                self._run_here(ticket)
            elif (t := self._take()) is not None:
                if t in self._tasks and t not in self._done:  # (not discarded)
                    self._run_here(t)
            elif self._here:
                self._run_here(min(self._here))
            else:  # the child has it
                self._receive(block=True)
            self._receive(block=False)
        returned, value = self._done.pop(ticket)
        del self._tasks[ticket]
        if returned:
            return value  # type: ignore[no-any-return]
        raise value

    def discard(self, tickets: Iterable[int]) -> None:
        """Drop tasks whose results are no longer wanted (this process skips them)."""
        for t in tickets:
            self._tasks.pop(t, None)
            self._done.pop(t, None)
            self._here.discard(t)

    def close(self) -> None:
        """Stop and reap the child; tasks without a result yet run here (when asked for)."""
        pid, self.pid = self.pid, None
        if pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        for fd in self._fds.values():
            with contextlib.suppress(OSError):
                os.close(fd)
        self._fds.clear()
        if pid is not None:
            with contextlib.suppress(ChildProcessError):
                os.waitpid(pid, 0)

    def __enter__(self) -> ForkPool[T, R]:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def _start(self) -> None:
        if not can_fork():
            return
        fds: list[int] = []
        try:
            for _ in range(3):
                fds += os.pipe()
            task_r, task_w, queue_r, queue_w, res_r, res_w = fds
            os.set_blocking(queue_r, False)  # shared by both processes: each polls, then tries to take
            for fd in (task_w, queue_w):  # the parent's writes: see _send
                os.set_blocking(fd, False)
            pid = os.fork()
        except OSError:  # no descriptors or no process to spare: everything runs here
            for fd in fds:
                os.close(fd)
            return
        if pid == 0:  # the child: serve tasks, then leave without the parent's exit handlers or buffers
            code = 0
            try:
                for fd in (task_w, queue_w, res_r):
                    os.close(fd)
                _serve(self._work, task_r, queue_r, res_w)
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        os.close(task_r)
        os.close(res_w)
        self.pid, self._fds = pid, {"tasks": task_w, "queue": queue_w, "take": queue_r, "results": res_r}

    def _take(self) -> int | None:
        """The next queued ticket, now taken by this process; None when the queue is empty."""
        try:
            rec = os.read(self._fds["take"], _TICKET.size)
        except BlockingIOError:
            return None
        return _TICKET.unpack(rec)[0] if len(rec) == _TICKET.size else None

    def _receive(self, block: bool) -> None:
        """Take the child's finished results (waiting for one when ``block``); a dead child's tasks run here."""
        while self.pid is not None and (block or _ready(self._fds["results"], 0)):
            block = False
            try:
                msg = _read_message(self._fds["results"])
            except OSError:
                msg = None
            if msg is None:  # dead: what it had runs here
                self.close()
                return
            t, status, payload = msg
            if t not in self._tasks:  # discarded meanwhile
                continue
            try:
                value = pickle.loads(payload) if status != _HERE else None
            except Exception:
                status = _HERE
            if status == _HERE or (status == _RAISED and not isinstance(value, Exception)):
                self._here.add(t)
            else:
                self._done[t] = (status == _OK, value)

    def _run_here(self, t: int) -> None:
        self._here.discard(t)
        try:
            self._done[t] = (True, self._work(self._tasks[t]))
        except Exception as exc:
            self._done[t] = (False, exc)


def _serve(work: Callable[[Any], Any], task_r: int, queue_r: int, res_w: int) -> None:
    gc.disable()  # a collection would touch (and so copy) every page inherited from the parent
    tasks: dict[int, bytes] = {}  # received, not taken yet (by either process)
    while True:
        if _ready(task_r, None, queue_r):
            msg = _read_message(task_r)
            if msg is None:  # the parent closed the pipe: done
                return
            tasks[msg[0]] = msg[2]
        try:
            rec = os.read(queue_r, _TICKET.size)
        except BlockingIOError:  # the parent took it first
            continue
        if len(rec) < _TICKET.size:
            return
        (t,) = _TICKET.unpack(rec)
        while t not in tasks:  # its task was written before its ticket
            msg = _read_message(task_r)
            if msg is None:
                return
            tasks[msg[0]] = msg[2]
        payload = tasks.pop(t)
        tasks = {k: v for k, v in tasks.items() if k > t}  # the queue is in ticket order: the parent took those
        try:
            status, value = _OK, work(pickle.loads(payload))
        except Exception as exc:
            status, value = _RAISED, exc
        try:
            out = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # the parent runs the task itself
            status, out = _HERE, b""
        _write(res_w, _HEADER.pack(t, status, len(out)) + out)


def _ready(fd: int, timeout_s: float | None, other: int | None = None) -> bool:
    """True when ``fd`` can be read now (waiting up to ``timeout_s``, None: until it or ``other`` can)."""
    poll = select.poll()
    for f in (fd,) if other is None else (fd, other):
        poll.register(f, select.POLLIN)
    events = poll.poll(None if timeout_s is None else 1000 * timeout_s)
    return any(f == fd for f, _ in events)


def _read_message(fd: int) -> tuple[int, int, bytes] | None:
    """(ticket, status, payload) of the next message, or None at the end of the pipe."""
    head = _read(fd, _HEADER.size)
    t, status, n = _HEADER.unpack(head) if head is not None else (-1, _HERE, 0)
    payload = _read(fd, n) if head is not None else None
    return None if payload is None else (t, status, payload)


def _write(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:  # a pipe takes what fits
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
