"""Printable board pages: page layout, a 100 mm check ruler, PDF/PNG bytes at an exact scale.

The page is a 1-bit image at ``dpi`` pixels per inch, so 1 px = 25.4 / dpi mm.
The marker area (a ChArUco board's chessboard area) comes from :func:`exocal.boards.board_image` (no margin) at
exactly ``dpi / 0.0254`` px/m; OpenCV rounds each marker's corners to whole
pixels, so every printed edge is within 0.5 px of ``marker_length_m``
(0.021 mm at 600 dpi). The PDF declares the same resolution (its MediaBox is
``px * 72 / dpi`` points), so printing at 100 % / actual size reproduces the
spec. Pure core: no terminal output, no typer/rich.
"""

from __future__ import annotations

import io as _io
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from exocal import __version__, boards
from exocal.boards import page_marks
from exocal.boards.edge_measure import board_label, measure_marker_edges_px, measure_square_edges_px
from exocal.errors import BoardError
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec

#: Page (width, height) [mm], portrait.
PAGE_SIZES_MM: dict[str, tuple[float, float]] = {"a4": (210.0, 297.0), "letter": (215.9, 279.4), "a3": (297.0, 420.0)}
MARGIN_MM = 10.0  # white margin on every side (most printers cannot print closer to the edge)
HEADER_MM = 30.0  # text block at the top
QUIET_MM = 6.0  # white gap between the marker area and the text / ruler
FOOTER_MM = 16.0  # check ruler with its labels at the bottom
RULER_MM = 100  # length of the check ruler [mm]
TOLERANCE_MM = 0.5  # caliper tolerance printed on the page (the lab procedure: +/- 0.5 mm) ...
#: ... or this share of the length measured if less: 0.5 mm on a 14.6 mm marker would pass a 97 % ("fit to page")
#: print, and a base board's print scale goes straight into the camera distance (pool-pnp fits no scale).
TOLERANCE_SHARE = 0.005


def tolerance_mm(length_mm: float) -> float:
    """The caliper tolerance [mm] of a printed length [mm]: the lab's 0.5 mm, or 0.5 % of it if less."""
    return min(TOLERANCE_MM, TOLERANCE_SHARE * length_mm)


MIN_DPI, MAX_DPI = 150, 2400


def mm_to_px(mm: float, dpi: float) -> float:
    return mm * dpi / 25.4


@dataclass(frozen=True)
class PrintedBoard:
    """One rendered page and where things are on it."""

    spec: BoardSpec
    page_name: str
    dpi: int
    image: Image.Image  # mode "1", (W, H) [px] = page size at ``dpi``
    board_origin_px: tuple[int, int]  # (x, y) [px] of the marker area's top-left pixel on the page
    board_size_px: tuple[int, int]  # (width, height) [px] of the marker area
    ruler_origin_px: tuple[int, int]  # (x, y) [px]: centre column of the 0 mm tick, baseline row
    marker_edges_px: Array  # (N, 2) [px] measured (width, height) of each printed marker, spec id order
    max_edge_error_mm: float  # worst |printed edge - spec edge| [mm] over all markers (and ChArUco squares)
    square_edges_px: Array | None = None  # ChArUco: (S, 2) [px] (width, height) of each black square

    @property
    def px_per_m(self) -> float:
        return self.dpi / 0.0254

    @property
    def marker_edge_mm(self) -> float:
        return self.spec.marker_length_m * 1000.0


def page_size_px(page: str, dpi: int) -> tuple[int, int]:
    """(width, height) [px] of a named page at ``dpi``."""
    if page not in PAGE_SIZES_MM:
        raise BoardError(f"unknown page size '{page}': expected one of {', '.join(PAGE_SIZES_MM)}")
    w_mm, h_mm = PAGE_SIZES_MM[page]
    return round(mm_to_px(w_mm, dpi)), round(mm_to_px(h_mm, dpi))


def printable_area_mm(page: str) -> tuple[float, float]:
    """(width, height) [mm] available to the marker area on ``page`` (margins, text, ruler removed)."""
    if page not in PAGE_SIZES_MM:
        raise BoardError(f"unknown page size '{page}': expected one of {', '.join(PAGE_SIZES_MM)}")
    w_mm, h_mm = PAGE_SIZES_MM[page]
    return w_mm - 2 * MARGIN_MM, h_mm - 2 * MARGIN_MM - HEADER_MM - FOOTER_MM - 2 * QUIET_MM


def check_fits(spec: BoardSpec, page: str) -> None:
    """Raise :class:`BoardError` when the marker area does not fit the printable area of ``page``."""
    width_m, height_m = boards.extent_m(spec)
    avail_w, avail_h = printable_area_mm(page)
    if width_m * 1000.0 > avail_w or height_m * 1000.0 > avail_h:
        larger = [p for p in PAGE_SIZES_MM if p != page and _fits(spec, p)]
        hint = f"use `page` {larger[0]}" if larger else "no supported page is large enough"
        raise BoardError(
            f"board {board_label(spec)} is {width_m * 1000:.1f} x {height_m * 1000:.1f} mm but the printable "
            f"area of the {page} page is {avail_w:.1f} x {avail_h:.1f} mm ({MARGIN_MM:g} mm margins, text and ruler): "
            f"{hint}, or split it into smaller boards with disjoint ids"
        )


def _fits(spec: BoardSpec, page: str) -> bool:
    width_m, height_m = boards.extent_m(spec)
    avail_w, avail_h = printable_area_mm(page)
    return width_m * 1000.0 <= avail_w and height_m * 1000.0 <= avail_h


def _font(size_px: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=max(8, size_px))


def _ids_text(ids: list[int]) -> str:
    if ids == list(range(ids[0], ids[0] + len(ids))):
        return f"{ids[0]}..{ids[-1]}"
    if len(ids) > 16:  # keep the line on the page; the full list is in the .json beside the PDF
        return ", ".join(str(i) for i in ids[:16]) + f", ... ({len(ids)} ids, see the .json)"
    return ", ".join(str(i) for i in ids)


def header_lines(spec: BoardSpec, page: str, dpi: int) -> list[str]:
    """The text printed above the board."""
    edge_mm = spec.marker_length_m * 1000.0
    w_m, h_m = boards.extent_m(spec)
    if spec.kind == "charuco":
        square_mm = float(spec.square_length_m or 0.0) * 1000.0
        legacy = "   legacy (pre-4.6) pattern" if spec.legacy_pattern else ""
        return [
            f"exocal ChArUco board: {spec.name or '(custom board)'}",
            f"{spec.dictionary}   {spec.squares_x} x {spec.squares_y} squares   "
            f"marker ids {_ids_text(spec.ids)} (OpenCV CharucoBoard order){legacy}",
            f"square {square_mm:.2f} mm   marker edge {edge_mm:.2f} mm   "
            f"chessboard {w_m * 1000:.1f} x {h_m * 1000:.1f} mm   {page} page, {dpi} dpi",
            "print at 100 % / actual size (no 'fit to page', no scaling),",
            f"measure a black square with calipers: must be {square_mm:.2f} mm +/- {tolerance_mm(square_mm):.2f} mm",
        ]
    return [
        f"exocal board: {spec.name or '(custom board)'}",
        f"{spec.dictionary}   {spec.markers_x} x {spec.markers_y} markers   "
        f"ids {_ids_text(spec.ids)} (row-major, top-left first)",
        f"marker edge {edge_mm:.2f} mm   separation {boards.gap_m(spec) * 1000:.2f} mm   "
        f"marker area {w_m * 1000:.1f} x {h_m * 1000:.1f} mm   {page} page, {dpi} dpi",
        "print at 100 % / actual size (no 'fit to page', no scaling),",
        f"measure with calipers: must be {edge_mm:.2f} mm +/- {tolerance_mm(edge_mm):.2f} mm",
    ]


def _draw_ruler(draw: ImageDraw.ImageDraw, x0: int, y_base: int, dpi: int) -> None:
    """100 mm ruler: a baseline with ticks every mm (longer every 5 and 10 mm), labels every 10 mm."""
    line_px = max(1, round(mm_to_px(0.2, dpi)))
    tick_px = max(1, round(mm_to_px(0.15, dpi)))
    x_end = x0 + round(mm_to_px(RULER_MM, dpi))
    draw.rectangle((x0 - tick_px // 2, y_base, x_end + tick_px // 2, y_base + line_px - 1), fill=0)
    font = _font(round(mm_to_px(2.5, dpi)))
    for k in range(RULER_MM + 1):
        x = x0 + round(mm_to_px(k, dpi))
        length_mm = 5.0 if k % 10 == 0 else 3.5 if k % 5 == 0 else 2.0
        top = y_base - round(mm_to_px(length_mm, dpi))
        draw.rectangle((x - tick_px // 2, top, x - tick_px // 2 + tick_px - 1, y_base - 1), fill=0)
        if k % 10 == 0:
            draw.text((x, y_base + line_px + round(mm_to_px(0.8, dpi))), str(k), fill=0, font=font, anchor="mt")
    draw.text(
        (x_end + round(mm_to_px(3, dpi)), y_base),
        f"mm: 0 to {RULER_MM} must measure {RULER_MM} mm +/- {tolerance_mm(RULER_MM):g} mm",
        fill=0,
        font=font,
        anchor="ls",
    )


#: A printed marker needs this many pixels per bit (its bits plus the black border on each side) to print cleanly.
MIN_PX_PER_BIT = 3


def check_marker_pixels(spec: BoardSpec, px_per_m: float, dpi: int) -> None:
    """Refuse a marker too small for ``dpi``: OpenCV draws it from whole pixels per bit."""
    bits = int(boards.get_dictionary(spec.dictionary).markerSize) + 2
    need = MIN_PX_PER_BIT * bits
    have = spec.marker_length_m * px_per_m
    if have < need:
        dpi_needed = int(np.ceil(need / have * dpi))
        fix = (
            f"raise `dpi` to {dpi_needed} or more, or print larger markers"
            if dpi_needed <= MAX_DPI
            else (f"print larger markers (it would need {dpi_needed} dpi, more than {MAX_DPI})")
        )
        raise BoardError(
            f"marker edge {spec.marker_length_m * 1000:.2f} mm is {have:.0f} px at {dpi} dpi: expected at least "
            f"{need} px ({bits} bits x {MIN_PX_PER_BIT}); {fix}"
        )


def render_page(spec: BoardSpec, page: str = "a4", dpi: int = 600) -> PrintedBoard:
    """Lay out ``spec`` on one ``page`` at ``dpi`` (raises BoardError when it does not fit)."""
    if not MIN_DPI <= dpi <= MAX_DPI:
        raise BoardError(f"`dpi` {dpi} is outside {MIN_DPI}..{MAX_DPI} dots per inch")
    boards.check_board(spec)
    check_fits(spec, page)
    page_w, page_h = page_size_px(page, dpi)
    px_per_m = dpi / 0.0254
    check_marker_pixels(spec, px_per_m, dpi)
    board = boards.board_image(spec, px_per_m)  # (h, w) uint8, 0 = black
    edges = measure_marker_edges_px(board, spec, px_per_m)
    max_err_mm = float(np.max(np.abs(edges / px_per_m - spec.marker_length_m)) * 1000.0)
    squares = None
    if spec.kind == "charuco":
        squares = measure_square_edges_px(board, spec, px_per_m)
        square_err = np.abs(squares / px_per_m - float(spec.square_length_m or 0.0)) * 1000.0
        max_err_mm = max(max_err_mm, float(np.max(square_err)))

    canvas = Image.new("L", (page_w, page_h), 255)
    draw = ImageDraw.Draw(canvas)
    margin = round(mm_to_px(MARGIN_MM, dpi))
    font = _font(round(mm_to_px(3.2, dpi)))
    line_h = round(mm_to_px(HEADER_MM / 5.0, dpi))
    for i, text in enumerate(header_lines(spec, page, dpi)):
        draw.text((margin, margin + i * line_h), text, fill=0, font=font)

    bh, bw = board.shape
    top = margin + round(mm_to_px(HEADER_MM + QUIET_MM, dpi))
    avail_h = round(mm_to_px(printable_area_mm(page)[1], dpi))
    bx = (page_w - bw) // 2
    key = page_marks.key_space_px(dpi)
    spare = avail_h - bh - (key if avail_h - bh >= key else 0)  # room for the id key below the board when it fits
    by = top + max(0, spare // 2)
    canvas.paste(Image.fromarray(board), (bx, by))  # uint8 (h, w) -> mode "L"

    ruler_x = margin + round(mm_to_px(5.0, dpi))
    ruler_y = page_h - margin - round(mm_to_px(FOOTER_MM - 6.0, dpi))
    _draw_ruler(draw, ruler_x, ruler_y, dpi)
    free_below = ruler_y - round(mm_to_px(8.0, dpi)) - (by + bh)
    page_marks.draw_marks(draw, spec, (bx, by), (bw, bh), dpi, _font(round(mm_to_px(2.4, dpi))), free_below)
    image = canvas.point(lambda v: 255 if v >= 128 else 0).convert("1", dither=Image.Dither.NONE)
    return PrintedBoard(
        spec=spec,
        page_name=page,
        dpi=dpi,
        image=image,
        board_origin_px=(bx, by),
        board_size_px=(bw, bh),
        ruler_origin_px=(ruler_x, ruler_y),
        marker_edges_px=edges,
        max_edge_error_mm=max_err_mm,
        square_edges_px=squares,
    )


def pdf_bytes(printed: PrintedBoard, created: datetime | None = None) -> bytes:
    """One-page PDF (lossless CCITT G4 image) whose MediaBox is the page at ``printed.dpi``.

    ``created`` fixes the creation/modification date (reproducible files); default: now.
    """
    buf = _io.BytesIO()
    stamp = created.utctimetuple() if created is not None else None  # Pillow takes a time.struct_time
    dates = {} if stamp is None else {"creationDate": stamp, "modDate": stamp}
    printed.image.save(
        buf,
        "PDF",
        resolution=float(printed.dpi),
        title=f"exocal board {printed.spec.name or ''}".strip(),
        creator=f"exocal {__version__}",
        **dates,
    )
    return buf.getvalue()


def png_bytes(printed: PrintedBoard) -> bytes:
    """1-bit PNG with the page DPI in its pHYs chunk."""
    buf = _io.BytesIO()
    printed.image.save(buf, "PNG", dpi=(printed.dpi, printed.dpi), optimize=True)
    return buf.getvalue()


@dataclass(frozen=True)
class OutputPlan:
    """Paths print-board writes; ``json`` is None when an identical spec file is already there."""

    pdf: Path
    png: Path
    json: Path | None
    json_text: str


def plan_outputs(spec: BoardSpec, out_pdf: Path | str, source: Path | None = None) -> OutputPlan:
    """Decide the three output paths; refuses to overwrite a different preset or the input spec.

    ``source`` is the BoardSpec JSON the board was loaded from (preset or user file), if any.
    """
    pdf = Path(out_pdf)
    if pdf.suffix.lower() != ".pdf":
        raise BoardError(f"`out_pdf` {pdf}: expected a file name ending in .pdf")
    if pdf.is_dir():
        raise BoardError(f"`out_pdf` {pdf}: is a folder; expected a .pdf file name")
    json_path = pdf.with_suffix(".json")
    for p in (pdf.with_suffix(".png"), json_path):  # the three files are written one after the other: none begun
        if p.is_dir():
            raise BoardError(
                f"`out_pdf` {pdf}: {p} beside it is a folder; expected room for the board's {p.suffix} file"
            )
    text = boards.spec_json(spec)
    if json_path.is_file():
        if json_path.read_text() == text or (source is not None and _same_file(json_path, source)):
            return OutputPlan(pdf, pdf.with_suffix(".png"), None, text)
        if _same_file(json_path.parent, boards.BOARDS_DIR) and json_path.stem in boards.preset_names():
            raise BoardError(
                f"`out_pdf` {pdf}: the spec beside it would overwrite preset '{json_path.stem}' with a different "
                f"board; name the output after the board (e.g. {spec.name or 'myboard'}.pdf) or use another folder"
            )
    return OutputPlan(pdf, pdf.with_suffix(".png"), json_path, text)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == Path(b).resolve()
    except OSError:
        return False
