"""`exocal print-board`: a PDF + PNG (+ spec JSON) that prints a board at exactly 100 % scale."""

from __future__ import annotations

import os
from datetime import datetime, timezone
from pathlib import Path

import typer

from exocal.cli.ui import console, error_boundary


def register(app: typer.Typer) -> None:
    @app.command("print-board")
    @error_boundary
    def print_board(
        board: str | None = typer.Argument(
            None, help="Preset name (see --list) or a BoardSpec JSON path (required unless --list)."
        ),
        out: Path | None = typer.Option(
            None, "--out", help="Output PDF (required unless --list); the .png and .json are written beside it."
        ),
        page: str = typer.Option("a4", "--page", help="Page size: a4, letter or a3."),
        dpi: int = typer.Option(600, "--dpi", help="Raster resolution in dots per inch (150..2400)."),
        list_: bool = typer.Option(False, "--list", help="List the preset boards: their use and size."),
    ) -> None:
        """Write BOARD as a PDF page (plus PNG and spec JSON) to print at 100 % / actual size."""
        from exocal.errors import ExocalError

        if list_:
            _list_presets()
            return
        if board is None or out is None:
            raise ExocalError("print-board needs BOARD and --out FILE.pdf (or --list to see the presets)")
        from exocal import boards
        from exocal.boards import print_page as printing
        from exocal.schema.json_io import atomic_write_bytes, atomic_write_text, check_output_folder

        page = page.lower()
        check_output_folder(out.parent, f"--out {out}")  # the folder of the three files, before rendering
        printing.page_size_px(page, dpi)  # validates the page name before any work
        spec = boards.load_board(board)
        preset = boards.BOARDS_DIR / f"{board}.json"
        source = preset if preset.is_file() else Path(board)
        plan = printing.plan_outputs(spec, out, source=source)
        printed = printing.render_page(spec, page=page, dpi=dpi)
        epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()  # reproducible PDFs (make boards)
        created = datetime.fromtimestamp(int(epoch), tz=timezone.utc) if epoch.isdigit() else None
        pdf, png = printing.pdf_bytes(printed, created=created), printing.png_bytes(printed)

        atomic_write_bytes(plan.pdf, pdf)
        atomic_write_bytes(plan.png, png)
        if plan.json is not None:
            atomic_write_text(plan.json, plan.json_text)
        spec_note = f", {plan.json}" if plan.json is not None else f" (spec {plan.pdf.with_suffix('.json')} unchanged)"
        console.print(f"wrote {plan.pdf}, {plan.png}{spec_note}", highlight=False, soft_wrap=True, markup=False)
        what, edge_mm = "marker edge", printed.marker_edge_mm
        if spec.kind == "charuco":
            what, edge_mm = "a black square", float(spec.square_length_m or 0.0) * 1000.0
        tol = printing.tolerance_mm(edge_mm)
        console.print(
            f"print at 100 % / actual size; {what} must measure {edge_mm:.2f} mm "
            f"+/- {tol:.2f} mm ({100 * tol / edge_mm:.1f} %; raster error {printed.max_edge_error_mm:.3f} mm at "
            f"{dpi} dpi)",
            highlight=False,
            soft_wrap=True,
        )


def _list_presets() -> None:
    from rich.table import Table

    from exocal.boards.catalog import preset_rows

    t = Table(title="preset boards (exocal print-board NAME --out NAME.pdf)")
    for col in ("name", "use", "markers", "marker edge", "marker area", "ids"):
        t.add_column(col, justify="right" if col in ("marker edge", "marker area") else "left")
    for r in preset_rows():
        t.add_row(r.name, r.use, f"{r.grid} {r.dictionary}", f"{r.marker_mm:.2f} mm",
                  f"{r.area_mm[0]:.1f} x {r.area_mm[1]:.1f} mm", r.ids)  # fmt: skip
    console.print(t)
