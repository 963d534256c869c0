"""The one error hierarchy of exocal.

Every error a user can cause (bad file, bad board, too few poses, lost robot
connection) is an :class:`ExocalError`. The CLI catches exactly these (and
pydantic's ``ValidationError``) and prints their one-line message.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


class ExocalError(Exception):
    """Base class: a message that says what was expected and what was found."""

    def __init__(self, message: str, **data: Any) -> None:
        super().__init__(message)
        self.message = message
        self.data = data

    def __str__(self) -> str:
        return self.message


class InputFileError(ExocalError):
    """A file is missing, unreadable, or does not match its schema."""

    def __init__(self, path: Path | str, problem: str, **data: Any) -> None:
        super().__init__(f"{path}: {problem}", path=str(path), **data)
        self.path = Path(path)


class OutputPathError(ExocalError):
    """An output path that cannot be written (under a file, read-only, not a folder); ``path`` is it."""

    def __init__(self, message: str, path: Path | str, **data: Any) -> None:
        super().__init__(message, path=str(path), **data)
        self.path = Path(path)


class BoardError(ExocalError):
    """Unknown preset, invalid board spec, or colliding marker ids."""


class DetectionError(ExocalError):
    """The board could not be found where it was required."""


class SolveError(ExocalError):
    """Too few poses, degenerate motion, or a solve that did not converge."""


class RobotLinkError(ExocalError):
    """Lost connection, stale state, or a refused command to the robot."""


class CameraError(ExocalError):
    """A camera backend could not be opened or returned no frame."""


class SourceEndedError(CameraError):
    """A finite source (a video file, a folder of images) has given every frame it has."""
