"""Detection of one board over the frames of a capture (images in, observations out)."""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any, Generic, TypeVar

import cv2
import numpy as np

from exocal.errors import DetectionError, ExocalError
from exocal.schema import BoardSpec
from exocal.vision.detect import BoardObservation, Detection, describe_miss, detect_board
from exocal.vision.pool import MAX_AUTO_WORKERS, default_workers, pool_context, pool_plan

__all__ = ["MAX_AUTO_WORKERS", "default_workers"]  # also where they were before vision.pool


@dataclasses.dataclass(frozen=True)
class FrameDetections:
    """Per-frame observations of the board (None where it was not found) and the first raw detection."""

    observations: list[BoardObservation | None]
    first: Detection | None  # for diagnostics (what a frame showed when the board was missed)


def detect_frames(
    images: Iterable[np.ndarray], board: BoardSpec, corner_refine: str = "edge", where: str = "<frames>"
) -> FrameDetections:
    """Detect ``board`` in each (H, W[, 3]) image; a :class:`DetectionError` when it is in none of them.

    ``images`` may be a lazy iterable (one frame in memory at a time); ``where`` names the frames in errors.
    """
    return _collect((detect_board(img, board, corner_refine) for img in images), board, where)


def _collect(results: Iterable[tuple[BoardObservation, Detection]], board: BoardSpec, where: str) -> FrameDetections:
    obs: list[BoardObservation | None] = []
    first: Detection | None = None
    for o, det in results:
        first = first or det
        obs.append(o if o.n_corners else None)
    if all(o is None for o in obs) and first is not None:
        raise DetectionError(f"{where}: in all {len(obs)} frames: " + describe_miss(first, board))
    return FrameDetections(obs, first)


S = TypeVar("S")


def detect_sources(
    sources: Sequence[S],
    load: Callable[[S], np.ndarray],
    board: BoardSpec,
    corner_refine: str = "edge",
    where: str = "<frames>",
    workers: int = 0,
    on_frame: Callable[[int], object] | None = None,
) -> FrameDetections:
    """Like :func:`detect_frames` over ``load(source)`` of each source, on ``workers`` threads or processes.

    ``workers`` (:func:`exocal.vision.pool.pool_plan`): 1 detects in this thread; 0 one per core (threads
    of this process on up to :data:`~exocal.vision.pool.THREADS_UP_TO_CORES` cores, processes beyond);
    n > 1 starts n processes. Each worker loads its own frames (``load`` must be a module-level function),
    so only the observations travel back and no image is held after its detection. A frame that fails to
    load is loaded again here so its own error is raised. ``on_frame(i)`` is called as frame i is done
    (in order).
    """
    with start_detection(sources, load, board, corner_refine, where, workers) as pending:
        return pending.collect(on_frame)


def start_detection(
    sources: Sequence[S],
    load: Callable[[S], np.ndarray],
    board: BoardSpec,
    corner_refine: str = "edge",
    where: str = "<frames>",
    workers: int = 0,
) -> PendingDetections[S]:
    """:func:`detect_sources` begun in the background: the workers detect while the caller goes on.

    Returns at once (a process pool's jobs are handed over on a thread: that waits for the fork server);
    the results come from :meth:`PendingDetections.collect`. With one worker nothing runs before
    ``collect``. Use it as a context manager (or call ``close``) so the pool shuts down however the
    caller leaves.
    """
    if workers < 0:
        raise ExocalError(f"workers must be >= 0 (0: one per core), got {workers}")
    kind, n = pool_plan(workers)
    return PendingDetections(
        list(sources),
        load,
        board,
        corner_refine,
        where,
        kind if min(n, len(sources)) > 1 else "none",
        min(n, len(sources)),
    )


class PendingDetections(Generic[S]):
    """Detections of :func:`start_detection` on their way: :meth:`collect` waits for them, in frame order."""

    def __init__(
        self,
        sources: list[S],
        load: Callable[[S], np.ndarray],
        board: BoardSpec,
        corner_refine: str,
        where: str,
        kind: str,
        n_workers: int,
    ) -> None:
        self._sources, self._load, self._board = sources, load, board
        self._corner_refine, self._where = corner_refine, where
        self.kind = kind  # "none" (this thread, at collect), "threads" or "processes"
        self._pool: ProcessPoolExecutor | ThreadPoolExecutor | None = None
        self._futures: list[Future[Any]] = []
        self._error: BaseException | None = None
        self._submitter: threading.Thread | None = None
        self._cv_threads: int | None = None
        if kind == "threads":  # OpenCV, ISA-L and numpy's large loops leave the GIL: no process start-up
            # one OpenCV thread per call, as in a worker process: the threads are the parallelism (OpenCV's
            # own pool on top only spins for work, ~0.2-0.3 s of CPU over a capture); restored by close
            self._cv_threads = cv2.getNumThreads()
            cv2.setNumThreads(1)
            self._pool = ThreadPoolExecutor(n_workers, thread_name_prefix="exocal-detect")
            self._submit()
        elif kind == "processes":
            ctx = pool_context(_preload(load))
            self._pool = ProcessPoolExecutor(n_workers, mp_context=ctx, initializer=_worker_init)
            # submitting blocks until the fork server has imported the detector: not on the caller's time
            self._submitter = threading.Thread(target=self._submit, name="exocal-detect-submit", daemon=True)
            self._submitter.start()

    def _submit(self) -> None:
        assert self._pool is not None
        try:
            for s in self._sources:
                job = (self._load, s, self._board, self._corner_refine)
                self._futures.append(self._pool.submit(_load_and_detect, job))
        except BaseException as exc:  # e.g. the pool could not start: collect raises it
            self._error = exc

    def collect(self, on_frame: Callable[[int], object] | None = None) -> FrameDetections:
        """The observations of every source in order (``on_frame(i)`` as frame i is in); refuses a board
        found in no frame (:class:`DetectionError`) and re-raises a frame's loading error. The pool is shut
        down once every frame is in."""
        if self._pool is None:
            results: Iterable[tuple[BoardObservation, Detection]] = (
                detect_board(self._load(s), self._board, self._corner_refine) for s in self._sources
            )
        else:
            if self._submitter is not None:
                self._submitter.join()
            if self._error is not None:
                raise self._error
            results = _reraise((f.result() for f in self._futures), self._sources, self._load)
        out = _collect(_tick(results, on_frame), self._board, self._where)
        # every frame is in: the workers go (no thread of theirs is left when the solve forks its fold fits:
        # exocal.estimation.fork_pool) and the caller's OpenCV calls get OpenCV's threads back
        self.close()
        return out

    def close(self) -> None:
        """Shut the pool down (pending jobs cancelled); safe to call twice."""
        if self._pool is not None:
            if self._submitter is not None:
                self._submitter.join()
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self._restore_cv_threads()

    def _restore_cv_threads(self) -> None:
        if self._cv_threads is not None:
            cv2.setNumThreads(self._cv_threads)
            self._cv_threads = None

    def __enter__(self) -> PendingDetections[S]:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def _preload(load: Callable[..., Any]) -> list[str]:
    """Modules the fork server imports once for every worker: the detector and the loader's module."""
    func = getattr(load, "func", load)  # a functools.partial names its function
    module = getattr(func, "__module__", None)
    return ["exocal.vision.detect", *([module] if module and module != "__main__" else [])]


def _worker_init() -> None:
    cv2.setNumThreads(1)  # one core per worker: the pool is the parallelism


def _load_and_detect(job: tuple[Callable[[Any], np.ndarray], Any, BoardSpec, str]) -> Any:
    load, source, board, corner_refine = job
    try:
        img = load(source)
    except Exception:  # its error may not survive pickling: the parent loads it again to raise it
        return None
    return detect_board(img, board, corner_refine)


def _reraise(
    results: Iterable[tuple[BoardObservation, Detection] | None], sources: Sequence[S], load: Callable[[S], np.ndarray]
) -> Iterator[tuple[BoardObservation, Detection]]:
    for s, r in zip(sources, results, strict=True):
        if r is None:
            load(s)  # raises the loader's own error
            raise ExocalError(f"{s}: could not be loaded in a detection worker")
        yield r


def _tick(results: Iterable[Any], on_frame: Callable[[int], object] | None) -> Iterator[Any]:
    for i, r in enumerate(results):
        yield r
        if on_frame is not None:
            on_frame(i)


def with_corner_noise(
    observations: Sequence[BoardObservation | None], noise_px: float, rng: np.random.Generator
) -> list[BoardObservation | None]:
    """The observations with Gaussian noise of ``noise_px`` [px, 1 sigma] added to every corner (frame order)."""
    if noise_px <= 0:
        return list(observations)
    return [
        None
        if o is None
        else dataclasses.replace(
            o, image_points_px=o.image_points_px + rng.normal(0, noise_px, o.image_points_px.shape)
        )
        for o in observations
    ]
