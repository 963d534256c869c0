"""An output folder holds one run's outputs: what an earlier run of an exocal command left there and this run did
not write (a picture it skipped, another command's result) is removed, and said so."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from rich.markup import escape

from exocal.cli.ui import console


def remove_stale(candidates: Iterable[Path], written: Iterable[Path]) -> list[Path]:
    """Remove each of ``candidates`` (files exocal commands write) that exists and is not in ``written``, and each
    folder of them left empty; the paths removed (:func:`say_removed` prints them)."""
    keep = set(written)
    removed = [p for p in candidates if p not in keep and p.is_file()]
    for p in removed:
        p.unlink()
    for folder in {p.parent for p in removed}:
        if not any(folder.iterdir()):
            folder.rmdir()
    return removed


def say_removed(paths: Iterable[Path]) -> None:
    for p in paths:
        console.print(escape(f"removed {p} (an earlier run's, not written by this one)"), highlight=False)


def pool_outputs(out: Path, arm_names: Iterable[str]) -> list[Path]:
    """The files pool-pnp and bimanual write in ``out`` for a station's arms."""
    names = ["pool_pnp.json", "bimanual.json", "calibration_results.json", *(f"overlay_{a}.png" for a in arm_names)]
    return [out / n for n in names]
