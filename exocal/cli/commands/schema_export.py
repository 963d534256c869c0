"""`exocal schema`: export the JSON Schema of every file format."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from exocal.cli.ui import console, error_boundary


def register(app: typer.Typer) -> None:
    @app.command("schema")
    @error_boundary
    def schema(
        out: Path = typer.Option(Path("docs/schema"), "--out", help="Folder for the *.schema.json files."),
    ) -> None:
        """Export JSON Schemas of every exocal file format to OUT."""
        from exocal.schema import FILE_MODELS
        from exocal.schema.json_io import atomic_write_text, check_output_folder

        check_output_folder(out, f"--out {out}")  # a folder, before any file is written
        for name, model in FILE_MODELS.items():
            path = out / f"{name}.schema.json"
            atomic_write_text(path, json.dumps(model.model_json_schema(), indent=2) + "\n")
            console.print(f"wrote {path}", highlight=False, markup=False)
