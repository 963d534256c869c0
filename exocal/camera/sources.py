"""Frame sources for ``pool-pnp`` / ``bimanual``: a folder of images, a video file, or a live camera.

Every source yields ``(label, BGR image)`` pairs. Folder and video sources are finite
(``live = False``); a live camera (``opencv:...``, ``realsense...``) is delegated to
:func:`exocal.camera.open_camera` and yields frames until closed (``live = True``).
Also here: reading intrinsics (a CameraIntrinsics file or a capture manifest with ``camera.K``);
frames are checked against their image size by :func:`exocal.baseboard.tracker.check_image_size`.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
from pydantic import ValidationError

from exocal.errors import CameraError, InputFileError
from exocal.files.capture_folder import IMAGE_SUFFIXES, IMREAD_FLAGS
from exocal.schema import CalibrationResult, CameraIntrinsics, CaptureManifest
from exocal.schema.json_io import declared_format, load_json, validation_message

#: A key reader returns the key pressed since the last call, or None (called once per frame).
KeyReader = Callable[[], "str | None"]

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg")
LIVE_PREFIXES = ("opencv:", "realsense")


class FrameSource(Protocol):
    name: str
    live: bool

    def frames(self) -> Iterator[tuple[str, np.ndarray]]:
        """``(label, (H, W, 3) uint8 BGR)`` pairs."""
        ...

    def close(self) -> None: ...


class FolderSource:
    """Images of a folder in name order (other files are ignored)."""

    live = False

    def __init__(self, folder: Path | str) -> None:
        self.folder = Path(folder)
        self.paths = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.paths:
            raise InputFileError(self.folder, f"no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
        self.name = self.folder.name

    def __len__(self) -> int:
        return len(self.paths)

    def frames(self) -> Iterator[tuple[str, np.ndarray]]:
        for p in self.paths:
            img = cv2.imread(str(p), IMREAD_FLAGS)
            if img is None:
                raise InputFileError(p, "cannot read image (truncated or not an image)")
            yield p.name, img

    def close(self) -> None:
        pass


class VideoSource:
    """Frames of a video file (``<file>#<index>`` labels)."""

    live = False

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        cap = cv2.VideoCapture(str(self.path))
        ok = cap.isOpened()
        cap.release()
        if not ok:
            raise InputFileError(self.path, "cannot open as a video (unsupported codec or not a video)")
        self.name = self.path.stem

    def frames(self) -> Iterator[tuple[str, np.ndarray]]:
        cap = cv2.VideoCapture(str(self.path))
        try:
            i = 0
            while True:
                ok, img = cap.read()
                if not ok or img is None:
                    break
                yield f"{self.path.name}#{i:05d}", img
                i += 1
        finally:
            cap.release()

    def close(self) -> None:
        pass


class CameraSource:
    """A live camera (anything with ``grab() -> BGR``, ``name``, ``image_size``, ``close()``)."""

    live = True

    def __init__(self, camera: Any) -> None:
        self.camera = camera
        self.name = str(getattr(camera, "name", "camera"))

    def intrinsics_hint(self) -> CameraIntrinsics | None:
        hint = getattr(self.camera, "intrinsics_hint", None)
        return hint() if callable(hint) else None

    def frames(self) -> Iterator[tuple[str, np.ndarray]]:
        i = 0
        while True:
            yield f"{self.name}#{i:05d}", self.camera.grab()
            i += 1

    def close(self) -> None:
        self.camera.close()


def is_live_spec(source: str) -> bool:
    return source.startswith(LIVE_PREFIXES)


def open_source(source: str) -> FrameSource:
    """A folder, a video file, or a live camera spec (``opencv:0``, ``realsense[:serial]``)."""
    if is_live_spec(source):
        try:
            from exocal.camera import open_camera
        except ImportError as exc:  # pragma: no cover - the camera package ships with exocal
            raise CameraError(f"live camera '{source}' needs exocal.camera.open_camera: {exc}") from exc
        return CameraSource(open_camera(source))
    p = Path(source)
    if p.is_dir():
        return FolderSource(p)
    if p.is_file():
        if p.suffix.lower() in IMAGE_SUFFIXES:
            raise InputFileError(p, "is a single image: pass the folder that holds the frames")
        return VideoSource(p)
    raise InputFileError(
        p,
        "not found: expected a folder of images, a video file (" + ", ".join(VIDEO_SUFFIXES) + "), "
        "a live camera (opencv:<index|path|url>, realsense[:serial]) or `sim`",
    )


def load_intrinsics(path: Path | str) -> CameraIntrinsics:
    """An intrinsics file (``{"K", "dist", "image_size"}``), a capture manifest with ``camera.K`` set, or a
    ``calibration.json`` of ``exocal solve`` (the intrinsics it solved with)."""
    data = load_json(path)
    if declared_format(data) == "exocal.calibration/1":
        try:
            cal = CalibrationResult.model_validate(data)
        except ValidationError as exc:
            raise InputFileError(path, f"not a valid CalibrationResult: {validation_message(exc)}") from exc
        return CameraIntrinsics(K=cal.K, dist=cal.dist, image_size=cal.image_size)
    if isinstance(data, dict) and data.get("format") == "exocal.capture/1":
        try:
            man = CaptureManifest.model_validate(data)
        except ValidationError as exc:
            raise InputFileError(path, f"not a valid CaptureManifest: {validation_message(exc)}") from exc
        if man.camera.K is None:
            raise InputFileError(
                path, "field 'camera.K' is null: this capture has no intrinsics; pass an intrinsics file"
            )
        dist = man.camera.dist if man.camera.dist is not None else [0.0] * 5
        return CameraIntrinsics(K=man.camera.K, dist=dist, image_size=man.camera.image_size)
    try:
        return CameraIntrinsics.model_validate(data)
    except ValidationError as exc:
        raise InputFileError(
            path,
            f"not a valid CameraIntrinsics ({{'K', 'dist', 'image_size'}}) nor a capture.json with camera.K: "
            f"{validation_message(exc)}",
        ) from exc


def stream_keys(stream: Any) -> KeyReader:
    """Keys from a non-terminal stream (scripts, tests): one character per frame; end of input = ``q``."""

    def read() -> str | None:
        ch = stream.read(1)
        if not ch:
            return "q"
        return ch.lower() if ch.strip() else None

    return read


@contextlib.contextmanager
def key_reader(stream: Any = None) -> Iterator[KeyReader]:
    """Non-blocking single keys: a terminal in cbreak mode (restored on exit), else :func:`stream_keys`."""
    stream = sys.stdin if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    if not (callable(isatty) and isatty()):
        yield stream_keys(stream)
        return
    import select
    import termios
    import tty

    fd = stream.fileno()
    old = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)

        def read() -> str | None:
            ready, _, _ = select.select([stream], [], [], 0)
            return stream.read(1).lower() if ready else None

        yield read
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)
