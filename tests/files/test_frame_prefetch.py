"""Frames inflated ahead in a child process (exocal.files.frame_prefetch): the same pixels, each frame once,
bounded, and no fork while other threads run."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from exocal.errors import InputFileError
from exocal.files import frame_prefetch
from exocal.files.capture_folder import read_gray

pytest.importorskip("isal")


@pytest.fixture(autouse=True)
def _no_prefetch_left() -> Iterator[None]:
    yield
    frame_prefetch.stop()


def _frames(tmp_path: Path, n: int, channels: int = 3) -> list[Path]:
    rng = np.random.default_rng(3)
    paths = []
    for i in range(n):
        shape = (48, 64, channels) if channels > 1 else (48, 64)
        p = tmp_path / f"{i:03d}.png"
        cv2.imwrite(str(p), rng.integers(0, 256, shape, dtype=np.uint8))
        paths.append(p)
    return paths


def _start(paths: list[Path], max_bytes: int = frame_prefetch.MAX_BYTES) -> frame_prefetch.Prefetch:
    pf = frame_prefetch.start(paths, max_bytes, allow_threads=True)  # other tests may have left threads
    assert pf is not None
    return pf


@pytest.mark.parametrize("channels", [1, 3])
def test_a_prefetched_frame_has_the_pixels_the_reader_decodes(tmp_path: Path, channels: int) -> None:
    paths = _frames(tmp_path, 3, channels)
    expected = [read_gray(p, (64, 48)) for p in paths]  # no prefetch running: the reader decodes
    _start(paths)
    for p, want in zip(paths, expected, strict=True):
        got = read_gray(p, (64, 48))
        assert got.dtype == want.dtype and np.array_equal(got, want)


def test_each_frame_is_handed_out_once_and_by_its_path(tmp_path: Path) -> None:
    paths = _frames(tmp_path, 2)
    _start(paths)
    assert frame_prefetch.take(tmp_path / "." / paths[0].name) is not None  # the same file, another spelling
    assert frame_prefetch.take(paths[0]) is None  # taken already: the reader decodes it again
    assert frame_prefetch.take(tmp_path / "elsewhere.png") is None
    assert frame_prefetch.take(paths[1]) is not None


def test_frames_past_the_shared_maps_size_are_left_to_the_reader(tmp_path: Path) -> None:
    paths = _frames(tmp_path, 3)
    pf = _start(paths, max_bytes=48 * (64 * 3 + 1))  # room for one frame's inflated rows
    assert pf.take(paths[0]) is not None
    assert pf.take(paths[1]) is None and pf.take(paths[2]) is None
    assert read_gray(paths[1], (64, 48)).shape == (48, 64)  # the reader decodes what was not prefetched


def test_a_damaged_or_missing_frame_gets_the_readers_own_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\nnot a png")
    missing = tmp_path / "missing.png"
    _start([bad, missing])
    for p in (bad, missing):
        with pytest.raises(InputFileError, match="cannot read image"):
            read_gray(p, (64, 48))


def test_a_wrong_size_is_refused_for_a_prefetched_frame_too(tmp_path: Path) -> None:
    paths = _frames(tmp_path, 1)
    _start(paths)
    with pytest.raises(InputFileError, match="image is 64x48"):
        read_gray(paths[0], (640, 480))


def test_stop_ends_the_child_and_forgets_the_frames(tmp_path: Path) -> None:
    paths = _frames(tmp_path, 2)
    pf = _start(paths)
    frame_prefetch.stop()
    assert frame_prefetch.take(paths[0]) is None
    assert pf.take(paths[0]) is None  # closed: nothing is handed out
    assert pf._pid is None  # the child was reaped


def test_nothing_is_forked_while_other_threads_run(tmp_path: Path) -> None:
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        assert frame_prefetch.start(_frames(tmp_path, 1)) is None
        assert frame_prefetch.take(tmp_path / "000.png") is None
    finally:
        release.set()
        other.join()


def test_a_failed_fork_starts_nothing_and_leaves_no_pipe_open(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    paths = _frames(tmp_path, 2)
    opened: list[int] = []
    real_pipe = os.pipe

    def pipe() -> tuple[int, int]:
        fds = real_pipe()
        opened.extend(fds)
        return fds

    def fork() -> int:
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(os, "pipe", pipe)
    monkeypatch.setattr(os, "fork", fork)
    assert frame_prefetch.start(paths, allow_threads=True) is None
    assert frame_prefetch.take(paths[0]) is None  # the reader decodes it itself
    assert len(opened) == 2
    for fd in opened:
        with pytest.raises(OSError):
            os.fstat(fd)  # closed
    gray = cv2.cvtColor(cv2.imread(str(paths[0])), cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(read_gray(paths[0], (64, 48)), gray)
