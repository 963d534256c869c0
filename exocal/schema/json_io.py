"""Reading and writing exocal files: pydantic validation with one-line errors, atomic writes."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ValidationError

from exocal.errors import InputFileError

M = TypeVar("M", bound=BaseModel)


def validation_message(err: ValidationError) -> str:
    """One line: the first failing field (dotted path) and what was expected."""
    first = err.errors()[0]
    loc = ".".join(str(p) for p in first["loc"]) or "<top level>"
    more = f" (+{err.error_count() - 1} more)" if err.error_count() > 1 else ""
    return f"field '{loc}': {first['msg']}{more}"


def load_json(path: Path | str) -> object:
    p = Path(path)
    if not p.is_file():
        raise InputFileError(p, "file not found" if not p.exists() else "is not a file")
    try:
        return json.loads(p.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(p, f"cannot read: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise InputFileError(p, f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from exc


def load_model(model: type[M], path: Path | str) -> M:
    """Load and validate ``path`` as ``model``; errors name the file and the field."""
    data = load_json(path)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise InputFileError(path, f"not a valid {model.__name__}: {validation_message(exc)}") from exc


def atomic_write_bytes(path: Path | str, data: bytes) -> None:
    """Write to a temp file in the same folder, then rename over ``path``."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: Path | str, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def save_model(model: BaseModel, path: Path | str) -> None:
    atomic_write_text(path, model.model_dump_json(indent=2) + "\n")


def atomic_write_with(path: Path | str, writer: Callable[[Path], None]) -> None:
    """Call ``writer(tmp_path)`` (e.g. ``cv2.imwrite``) then rename the result over ``path``."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.stem}.tmp{p.suffix}")
    try:
        writer(tmp)
        if not tmp.exists():
            raise InputFileError(p, "writer produced no file")
        os.replace(tmp, p)
    finally:
        tmp.unlink(missing_ok=True)
