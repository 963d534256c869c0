"""Reading and writing exocal files: pydantic validation with one-line errors, atomic writes."""

from __future__ import annotations

import contextlib
import difflib
import json
import os
import tempfile
import typing
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ValidationError

from exocal.errors import InputFileError, OutputPathError

M = TypeVar("M", bound=BaseModel)


def validation_message(err: ValidationError) -> str:
    """One line: the first failing field (dotted path) and what was expected.

    Two common slips read plainly: a misspelt field (a required one missing beside an unknown one at the same
    level: "'rpy_deg' is not a field here (expected 'rpy_rad')") and a list of the wrong length for a fixed-size
    one ("expected 3 items, got 2")."""
    errors = err.errors()
    first = errors[0]
    msg = str(first["msg"]).removeprefix("Value error, ")
    more = f" (+{err.error_count() - 1} more)" if err.error_count() > 1 else ""
    if not first["loc"]:  # a whole-model check: its message names the field itself
        return f"{msg}{more}"
    loc = ".".join(str(p) for p in first["loc"])
    if first["type"] == "missing":
        parent = first["loc"][:-1]
        unknown = {str(e["loc"][-1]): e for e in errors if e["type"] == "extra_forbidden" and e["loc"][:-1] == parent}
        alike = difflib.get_close_matches(str(first["loc"][-1]), list(unknown), n=1, cutoff=0.6)
        if alike:  # a misspelt name (rpy_deg for rpy_rad), not any unknown field beside a missing one
            name = ".".join(str(p) for p in unknown[alike[0]]["loc"])
            rest = err.error_count() - 2  # the missing field and the misspelt one are one slip
            tail = f" (+{rest} more)" if rest else ""
            return f"field '{name}' is not a field here (expected '{first['loc'][-1]}'){tail}"
        if isinstance(first["loc"][-1], int) and isinstance(first["input"], list):
            short = [e for e in errors if e["type"] == "missing" and e["loc"][:-1] == parent]
            where = ".".join(str(p) for p in parent)
            n = len(first["input"]) + len(short)
            rest = err.error_count() - len(short)
            tail = f" (+{rest} more)" if rest else ""
            return f"field '{where}': expected {n} items, got {len(first['input'])}{tail}"
    return f"field '{loc}': {msg}{more}"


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
    declared, expected = declared_format(data), _expected_format(model)
    if declared is not None and expected is not None and declared != expected and declared.startswith("exocal."):
        raise InputFileError(path, f"is an {declared} file; expected {expected} (a {model.__name__})")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise InputFileError(path, f"not a valid {model.__name__}: {validation_message(exc)}") from exc


def declared_format(data: object) -> str | None:
    """The exocal format a loaded file declares (its ``format`` or ``schema_version``), None if none."""
    if not isinstance(data, dict):
        return None
    value = data.get("format", data.get("schema_version"))
    return value if isinstance(value, str) else None


def _expected_format(model: type[BaseModel]) -> str | None:
    """The one format value ``model`` accepts (its ``format`` / ``schema_version`` Literal), None if it has none."""
    for name in ("format", "schema_version"):
        field = model.model_fields.get(name)
        args = typing.get_args(field.annotation) if field is not None else ()
        if len(args) == 1 and isinstance(args[0], str):
            return args[0]
    return None


def atomic_write_bytes(path: Path | str, data: bytes) -> None:
    """Write to a temp file in the same folder, then rename over ``path`` (OutputPathError when it cannot)."""
    p = Path(path)
    tmp = ""
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except OSError as exc:
        if tmp:
            Path(tmp).unlink(missing_ok=True)
        raise OutputPathError(f"{p}: cannot write: {exc.strerror or exc}", p) from None
    except BaseException:
        if tmp:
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
    """Call ``writer(tmp_path)`` (e.g. ``cv2.imwrite``) then rename the result over ``path``.

    Nothing is left half-written: the temp file is removed on any failure, and a failure to
    write is an OutputPathError naming ``path``.
    """
    p = Path(path)
    tmp = p.with_name(f".{p.stem}.tmp{p.suffix}")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        writer(tmp)
        if not tmp.exists():
            raise OutputPathError(f"{p}: cannot write: the writer produced no file", p)
        os.replace(tmp, p)
    except OSError as exc:
        raise OutputPathError(f"{p}: cannot write: {exc.strerror or exc}", p) from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


def _probe_writable(folder: Path) -> None:
    """Create and remove a temp file in ``folder`` (OSError when that is not possible)."""
    fd, tmp = tempfile.mkstemp(prefix=".exocal-probe.", dir=folder)
    os.close(fd)
    os.unlink(tmp)


def check_output_folder(folder: Path | str, label: str, probe: Callable[[Path], None] | None = None) -> None:
    """Before any work: ``folder`` is a writable folder, or can be created as one.

    Raises OutputPathError, its message starting with ``label`` (what the caller calls the path),
    when ``folder`` is a file, lies under a file, or its nearest existing folder is not writable
    (``probe``, by default :func:`_probe_writable`, really creates and removes a temp file there,
    so this also holds for root, who ignores permission bits). Creates nothing that stays.
    """
    p = Path(folder)
    if p.exists() and not p.is_dir():
        raise OutputPathError(f"{label}: {p} exists and is not a folder; expected a folder (or a new path)", p)
    base = p
    while not base.exists() and base.parent != base:
        base = base.parent
    if not base.is_dir():
        raise OutputPathError(f"{label}: cannot create the folder {p}: {base} is a file, not a folder", p)
    try:
        (probe or _probe_writable)(base)
    except OSError as exc:
        raise OutputPathError(
            f"{label}: cannot write in {base} ({exc.strerror or exc}); expected a writable folder", p
        ) from None
