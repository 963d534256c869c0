"""Work on a daemon thread beside the command's own: a command that fails does not wait for it to finish."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, Generic, TypeVar

R = TypeVar("R")


class Background(Generic[R]):
    """``fn(*args)`` on a daemon thread; :meth:`result` waits for it (and raises what it raised)."""

    def __init__(self, fn: Callable[..., R], *args: Any) -> None:
        self._out: list[R] = []
        self._err: list[BaseException] = []
        name = f"exocal-{getattr(fn, '__name__', 'work')}"
        self._thread = threading.Thread(target=self._run, args=(fn, *args), daemon=True, name=name)
        self._thread.start()

    def _run(self, fn: Callable[..., R], *args: Any) -> None:
        try:
            self._out.append(fn(*args))
        except BaseException as exc:  # handed to the caller of result()
            self._err.append(exc)

    def result(self) -> R:
        self._thread.join()
        if self._err:
            raise self._err[0]
        return self._out[0]
