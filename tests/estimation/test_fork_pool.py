"""ForkPool: the same results (or exceptions) as running every task here, and no child left behind."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

from exocal.estimation import fork_pool
from exocal.estimation.fork_pool import ForkPool

PARENT = os.getpid()


REAL_OTHER_THREADS = fork_pool.other_threads
REAL_FREE_CORES = fork_pool.free_cores


@pytest.fixture(autouse=True)
def forkable(monkeypatch):
    """A free core, and no other thread (earlier tests of the suite may leave idle ones behind; the
    check itself is tested below), so that the pool forks whatever runs the tests."""
    monkeypatch.setattr(fork_pool, "free_cores", lambda: 1)
    monkeypatch.setattr(fork_pool, "other_threads", lambda: 0)


def reaped(pid: int) -> bool:
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


def work(seed: int) -> tuple[np.ndarray, float, int]:
    """Some float arithmetic whose bits depend on the order of operations, and where it ran."""
    x = np.random.default_rng(seed).normal(size=(40, 40))
    return np.linalg.solve(x @ x.T + np.eye(40), x[:, 0]), float(np.sum(np.sin(x))), os.getpid()


def work_and_tell(task: tuple[int, int]) -> tuple[np.ndarray, float, int]:
    """:func:`work`; in the child, first a byte on the pipe ``task[1]`` (the test waits for it)."""
    if os.getpid() != PARENT:
        os.write(task[1], b"x")
    return work(task[0])


def test_results_are_the_local_ones_bit_for_bit_and_both_processes_work() -> None:
    local = [work(s) for s in range(12)]
    r, w = os.pipe()
    try:
        with ForkPool(work_and_tell) as pool:
            tickets = [pool.submit((s, w)) for s in range(12)]
            pid = pool.pid
            assert pid is not None  # forked at the first submit
            assert os.read(r, 1) == b"x"  # the child has begun one
            got = [pool.result(t) for t in tickets]
    finally:
        os.close(r)
        os.close(w)
    assert reaped(pid) and pool.pid is None
    for (a, b, _), (c, d, _) in zip(local, got, strict=True):
        assert a.tobytes() == c.tobytes() and b.hex() == d.hex()
    assert pid in {p for _, _, p in got}  # the child did some of them


def test_results_can_be_asked_for_in_any_order() -> None:
    with ForkPool(work) as pool:
        tickets = [pool.submit(s) for s in range(6)]
        got = {t: pool.result(t) for t in reversed(tickets)}
    assert all(got[t][1] == work(s)[1] for t, s in zip(tickets, range(6), strict=True))


def test_no_fork_while_another_thread_runs_or_when_switched_off(monkeypatch) -> None:
    monkeypatch.setattr(fork_pool, "other_threads", REAL_OTHER_THREADS)
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert not fork_pool.can_fork()
        with ForkPool(work) as pool:
            t = pool.submit(3)
            assert pool.pid is None
            assert pool.result(t)[2] == PARENT  # ran here
    finally:
        stop.set()
        other.join()
    monkeypatch.setattr(fork_pool, "ENABLED", False)
    with ForkPool(work) as pool:
        pool.submit(1)
        assert pool.pid is None
    monkeypatch.setattr(fork_pool, "ENABLED", True)
    monkeypatch.setattr(fork_pool, "free_cores", lambda: 0)
    assert not fork_pool.can_fork()  # no free core: a child would only take turns with this process


class TwoArgError(Exception):
    """Pickles, but does not unpickle (its __init__ wants two arguments)."""

    def __init__(self, what: str, code: int) -> None:
        super().__init__(f"{what} ({code})")


def failing(task: tuple[int, int]) -> int:
    n, fd = task
    if os.getpid() != PARENT:
        os.write(fd, b"x")
    if n == 1:
        raise ValueError(f"task {n} failed")
    if n == 2:
        raise np.linalg.LinAlgError("singular")
    if n == 3:
        raise TwoArgError("odd", n)
    if n == 4:
        return lambda: 4  # type: ignore[return-value]  # a result that does not pickle
    return n * 10


@pytest.mark.parametrize("in_child", [True, False])
def test_a_task_raises_here_what_it_raised_in_the_child(in_child: bool, monkeypatch) -> None:
    if not in_child:
        monkeypatch.setattr(fork_pool, "ENABLED", False)
    r, w = os.pipe()
    try:
        with ForkPool(failing) as pool:
            tickets = [pool.submit((n, w)) for n in range(6)]
            assert (pool.pid is not None) == in_child
            if in_child:
                assert [os.read(r, 1) for _ in range(6)] == [b"x"] * 6  # the child took every task (in order)
            assert pool.result(tickets[0]) == 0
            with pytest.raises(ValueError, match="task 1 failed"):
                pool.result(tickets[1])
            with pytest.raises(np.linalg.LinAlgError, match="singular"):
                pool.result(tickets[2])
            with pytest.raises(TwoArgError, match=r"odd \(3\)"):  # did not survive pickling: run here
                pool.result(tickets[3])
            assert pool.result(tickets[4])() == 4  # the child could not send it: run here
            assert pool.result(tickets[5]) == 50
    finally:
        os.close(r)
        os.close(w)


def slow_in_child(fd: int) -> int:
    """In the child: say so over ``fd`` and hang (until killed); here: return at once."""
    if os.getpid() != PARENT:
        os.write(fd, b"x")
        time.sleep(600)
    return 7


def test_a_child_killed_mid_task_leaves_its_tasks_to_this_process() -> None:
    r, w = os.pipe()
    try:
        with ForkPool(slow_in_child) as pool:
            tickets = [pool.submit(w) for _ in range(3)]
            pid = pool.pid
            assert pid is not None
            assert os.read(r, 1) == b"x"  # the child runs the first task
            os.kill(pid, 9)
            assert [pool.result(t) for t in tickets] == [7, 7, 7]
            assert pool.pid is None and reaped(pid)  # the dead child was reaped at once
            assert pool.result(pool.submit(w)) == 7  # and no new one forked
            assert pool.pid is None
    finally:
        os.close(r)
        os.close(w)


def test_closing_with_work_in_the_child_kills_and_reaps_it() -> None:
    r, w = os.pipe()
    try:
        pool: ForkPool[int, int] = ForkPool(slow_in_child)
        pool.submit(w)
        pid = pool.pid
        assert pid is not None and os.read(r, 1) == b"x"
        pool.close()
        assert reaped(pid)
        pool.close()  # twice: nothing happens
    finally:
        os.close(r)
        os.close(w)


def test_discarded_tasks_are_not_returned_and_do_not_block() -> None:
    with ForkPool(work) as pool:
        tickets = [pool.submit(s) for s in range(8)]
        pool.discard(tickets[2:])
        assert [pool.result(t)[1] for t in tickets[:2]] == [work(0)[1], work(1)[1]]
        later = pool.submit(9)
        assert pool.result(later)[1] == work(9)[1]
        assert not pool._tasks and not pool._done  # nothing kept


def call(task) -> int:
    return task()


def test_a_task_that_does_not_pickle_runs_here() -> None:
    with ForkPool(call) as pool:
        t = pool.submit(lambda: os.getpid())
        assert pool.pid is not None and pool.result(t) == PARENT


def test_a_result_is_taken_once() -> None:
    with ForkPool(work) as pool:
        t = pool.submit(1)
        pool.result(t)
        with pytest.raises(KeyError, match="ticket 0"):
            pool.result(t)


def test_free_cores_are_the_cores_no_other_process_wants(tmp_path, monkeypatch) -> None:
    cores = len(os.sched_getaffinity(0))
    assert REAL_FREE_CORES() <= cores - 1  # this process is running as it reads
    loadavg = tmp_path / "loadavg"
    loadavg.write_text("3.10 2.50 1.90 4/412 98765\n")
    monkeypatch.setattr(fork_pool, "LOADAVG", str(loadavg))
    tasks = tmp_path / "task"
    for tid, state in ((101, "R"), (102, "S"), (103, "R")):  # this thread, an idle one, a spinning worker
        (tasks / str(tid)).mkdir(parents=True)
        (tasks / str(tid) / "stat").write_text(f"{tid} (python (x)) {state} 1 2 3\n")
    monkeypatch.setattr(fork_pool, "TASKS", str(tasks))
    assert REAL_FREE_CORES() == cores - 3  # 4 runnable, 2 of them ours: two other processes
    loadavg.write_text("0.10 0.20 0.30 2/412 98765\n")
    assert REAL_FREE_CORES() == cores - 1  # only ours
    monkeypatch.setattr(fork_pool, "LOADAVG", str(tmp_path / "missing"))
    assert REAL_FREE_CORES() == cores - 1  # unknown: all but this one


def big_work(task: np.ndarray) -> tuple[np.ndarray, int]:
    """A result far larger than a pipe holds (400 kB), with the process that made it."""
    return np.full(50_000, float(task[0])), os.getpid()


def test_large_tasks_and_results_flow_while_the_child_waits_to_send() -> None:
    """Tasks (40 kB each) are written while the child's results (400 kB each) fill their pipe: the caller
    takes results as it writes, else both would wait on each other for ever (the alarm turns that into a
    failure)."""
    import signal

    def hung(*_: object) -> None:
        raise TimeoutError("ForkPool.submit waited on the child while the child waited on it")

    old = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, 10.0)
    try:
        with ForkPool(big_work) as pool:
            tickets = [pool.submit(np.full(5_000, float(i))) for i in range(40)]
            got = [pool.result(t) for t in tickets]
            pid = pool.pid
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)
    assert pid is not None and pid in {p for _, p in got}  # the child made some of them
    for i, (x, _) in enumerate(got):
        assert x.shape == (50_000,) and np.all(x == float(i))
