"""Printed boards measure marker_length_m at 100 % scale (PNG decoded at its DPI, PDF scale parsed)."""

from __future__ import annotations

import io
import re
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
from board_images import grid_spec
from PIL import Image

from exocal import boards
from exocal.boards import print_page as printing
from exocal.errors import BoardError
from exocal.schema import BoardSpec
from exocal.vision import detect

DPI = 600
EDGE_TOL_MM = 0.05  # required accuracy of every printed marker edge at 600 dpi
LAYOUT_TOL_MM = 0.05  # per axis: every detected corner vs the spec geometry, after removing the board offset
RULER_TOL_PX = 1.0  # each ruler tick centre vs k mm at the page DPI


@pytest.fixture(scope="module")
def printed_pages() -> dict[str, printing.PrintedBoard]:
    specs = {name: boards.load_board(name) for name in boards.preset_names()}
    return {name: printing.render_page(s, _page(s), DPI) for name, s in specs.items()}


def _page(spec: BoardSpec) -> str:
    """a4, or a3 for the boards too large for it (charuco-5x7-36mm)."""
    w, h = boards.extent_m(spec)
    avail = printing.printable_area_mm("a4")
    return "a4" if w * 1000 <= avail[0] and h * 1000 <= avail[1] else "a3"


def _decode_png(printed: printing.PrintedBoard) -> tuple[np.ndarray, float]:
    im = Image.open(io.BytesIO(printing.png_bytes(printed)))
    dpi_x, dpi_y = im.info["dpi"]
    assert dpi_x == pytest.approx(dpi_y)
    return np.asarray(im.convert("L")), float(dpi_x)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["large-6x6", "coarse-3x3-arm1", "coarse-3x3-arm2", "even-larger-4x4", "hand-4x2"])
def test_png_markers_measure_spec_length(printed_pages: dict[str, printing.PrintedBoard], name: str) -> None:
    printed = printed_pages[name]
    spec = printed.spec
    gray, dpi = _decode_png(printed)
    assert dpi == pytest.approx(DPI, abs=0.01)
    mm_per_px = 25.4 / dpi
    det = detect.detect_markers(gray, spec.dictionary)
    assert sorted(det.ids.tolist()) == sorted(spec.ids)
    edges_mm = np.linalg.norm(det.corners_px - np.roll(det.corners_px, -1, axis=1), axis=2) * mm_per_px
    err = np.abs(edges_mm - spec.marker_length_m * 1000.0)
    assert err.max() < EDGE_TOL_MM, f"{name}: worst edge error {err.max():.4f} mm"
    assert printed.max_edge_error_mm < EDGE_TOL_MM

    # the whole layout (not just each edge) matches the spec geometry in mm
    geo = boards.geometry(spec)
    width_m, height_m = boards.extent_m(spec)
    truth_mm = np.stack([geo.corners_by_id[int(i)][:, :2] for i in det.ids]) * 1000.0  # (M, 4, 2) board frame
    truth_img_mm = np.stack([truth_mm[..., 0] + width_m * 500.0, height_m * 500.0 - truth_mm[..., 1]], axis=-1)
    # ArUco corners sit on pixel boundaries: pixel index + 0.5 is the distance from the image edge
    found_mm = (det.corners_px + 0.5 - np.asarray(printed.board_origin_px)) * mm_per_px
    layout_err = np.abs(found_mm - truth_img_mm)
    assert layout_err.max() < LAYOUT_TOL_MM, f"{name}: worst corner offset {layout_err.max():.4f} mm"


def _pdf_image_and_mediabox(pdf: bytes) -> tuple[int, int, tuple[float, ...], bytes]:
    width = int(re.search(rb"/Width (\d+)", pdf).group(1))  # type: ignore[union-attr]
    height = int(re.search(rb"/Height (\d+)", pdf).group(1))  # type: ignore[union-attr]
    box = re.search(rb"/MediaBox \[\s*([-\d.\s]+)\]", pdf)
    assert box is not None and b"/CCITTFaxDecode" in pdf
    length = int(re.search(rb"/Length (\d+)", pdf).group(1))  # type: ignore[union-attr]
    start = pdf.index(b"stream", pdf.index(b"/CCITTFaxDecode")) + len(b"stream")
    start += 2 if pdf[start : start + 2] == b"\r\n" else 1
    return width, height, tuple(float(v) for v in box.group(1).split()), pdf[start : start + length]


def _g4_to_image(data: bytes, width: int, height: int) -> np.ndarray:
    """Wrap a raw CCITT G4 strip (as Pillow embeds it) in a minimal TIFF and decode it."""
    tags = [  # (tag, type, count, value): SHORT = 3, LONG = 4
        (256, 4, 1, width),
        (257, 4, 1, height),
        (258, 3, 1, 1),
        (259, 3, 1, 4),  # CCITT group 4
        (262, 3, 1, 1),  # BlackIsZero, as Pillow writes mode "1"
        (273, 4, 1, 0),  # strip offset, patched below
        (278, 4, 1, height),
        (279, 4, 1, len(data)),
    ]
    ifd_offset = 8
    data_offset = ifd_offset + 2 + 12 * len(tags) + 4
    tags[5] = (273, 4, 1, data_offset)
    ifd = struct.pack("<H", len(tags)) + b"".join(
        struct.pack("<HHI", t, typ, n) + (struct.pack("<HH", v, 0) if typ == 3 else struct.pack("<I", v))
        for t, typ, n, v in tags
    )
    tiff = b"II*\x00" + struct.pack("<I", ifd_offset) + ifd + struct.pack("<I", 0) + data
    return np.asarray(Image.open(io.BytesIO(tiff)).convert("L"))


@pytest.mark.slow
def test_pdf_declares_page_scale_and_holds_the_png_pixels(printed_pages: dict[str, printing.PrintedBoard]) -> None:
    printed = printed_pages["hand-4x2"]
    pdf = printing.pdf_bytes(printed)
    width, height, box, stream = _pdf_image_and_mediabox(pdf)
    assert (width, height) == printed.image.size
    # 1 px = 25.4 / dpi mm: the MediaBox (points, 1/72 in) is the pixel size at the page DPI
    assert box[2] - box[0] == pytest.approx(width * 72.0 / DPI, abs=1e-6)
    assert box[3] - box[1] == pytest.approx(height * 72.0 / DPI, abs=1e-6)
    page_mm = ((box[2] - box[0]) * 25.4 / 72.0, (box[3] - box[1]) * 25.4 / 72.0)
    assert page_mm == pytest.approx(printing.PAGE_SIZES_MM["a4"], abs=25.4 / DPI)
    png_gray, _ = _decode_png(printed)
    assert np.array_equal(_g4_to_image(stream, width, height), png_gray)


@pytest.mark.slow
def test_ruler_ticks_are_one_mm_apart(printed_pages: dict[str, printing.PrintedBoard]) -> None:
    printed = printed_pages["large-6x6"]
    gray = np.asarray(printed.image.convert("L"))
    x0, y_base = printed.ruler_origin_px
    x_end = x0 + round(printing.mm_to_px(printing.RULER_MM + 1.0, DPI))
    row = gray[y_base - round(printing.mm_to_px(1.0, DPI)), :x_end] < 128  # crosses every tick, no labels
    edges = np.diff(np.r_[0, row.astype(np.int8), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    centres = (starts + ends - 1) / 2.0
    assert len(centres) == printing.RULER_MM + 1
    expected = x0 + np.arange(printing.RULER_MM + 1) * DPI / 25.4
    assert np.abs(centres - expected).max() <= RULER_TOL_PX
    assert (centres[-1] - centres[0]) * 25.4 / DPI == pytest.approx(100.0, abs=0.05)


def test_header_carries_name_dictionary_ids_edge_and_instruction() -> None:
    spec = boards.load_board("coarse-3x3-arm1")
    text = "\n".join(printing.header_lines(spec, "a4", DPI))
    assert "coarse-3x3-arm1" in text and "DICT_6X6_250" in text and "217..225" in text
    assert "print at 100 % / actual size" in text
    edge_mm = spec.marker_length_m * 1000
    assert f"must be {edge_mm:.2f} mm +/- {0.005 * edge_mm:.2f} mm" in text  # 0.5 %: a 97 % print fails it
    odd = spec.model_copy(update={"ids": [1, 5, 9, 2, 6, 10, 3, 7, 11]})
    assert "1, 5, 9, 2, 6, 10, 3, 7, 11" in "\n".join(printing.header_lines(odd, "a4", DPI))


def test_too_large_board_refused_with_hint() -> None:
    with pytest.raises(BoardError, match=r"545\.0 x 545\.0 mm.*a4.*split"):
        printing.render_page(grid_spec(10, 0.05), "a4", DPI)
    # a board that only fits the larger page names it
    with pytest.raises(BoardError, match="`page` a3"):
        printing.check_fits(grid_spec(4, 0.055), "a4")
    printing.check_fits(grid_spec(4, 0.055), "a3")


def test_bad_page_and_dpi_refused() -> None:
    spec = boards.load_board("hand-4x2")
    with pytest.raises(BoardError, match="a4, letter, a3"):
        printing.render_page(spec, "a5", DPI)
    with pytest.raises(BoardError, match="`dpi` 10 is outside"):
        printing.render_page(spec, "a4", 10)


def test_letter_page_size_and_lower_dpi_error_is_half_pixel() -> None:
    printed = printing.render_page(boards.load_board("even-larger-4x4"), "letter", 300)
    assert printed.image.size == (round(215.9 / 25.4 * 300), round(279.4 / 25.4 * 300))
    assert printed.max_edge_error_mm <= 0.5 * 25.4 / 300 + 1e-9


def test_plan_outputs_protects_presets(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = boards.load_board("hand-4x2")
    fake = tmp_path / "presets"
    fake.mkdir()
    (fake / "hand-4x2.json").write_text(boards.spec_json(spec))
    (fake / "large-6x6.json").write_text(boards.spec_json(boards.load_board("large-6x6")))
    monkeypatch.setattr(boards, "BOARDS_DIR", fake)
    same = printing.plan_outputs(spec, fake / "hand-4x2.pdf")
    assert same.json is None and same.png == fake / "hand-4x2.png"
    with pytest.raises(BoardError, match="overwrite preset 'large-6x6'"):
        printing.plan_outputs(spec, fake / "large-6x6.pdf")
    elsewhere = printing.plan_outputs(spec, tmp_path / "x.pdf")
    assert elsewhere.json == tmp_path / "x.json" and elsewhere.json_text == boards.spec_json(spec)
    with pytest.raises(BoardError, match=r"\.pdf"):
        printing.plan_outputs(spec, tmp_path / "x.png")


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("pdftoppm") is None, reason="pdftoppm (poppler-utils) not installed")
def test_pdf_rasterised_by_poppler_measures_spec_length(
    printed_pages: dict[str, printing.PrintedBoard], tmp_path: Path
) -> None:
    printed = printed_pages["large-6x6"]
    pdf = tmp_path / "board.pdf"
    pdf.write_bytes(printing.pdf_bytes(printed))
    (bx, by), (bw, bh) = printed.board_origin_px, printed.board_size_px
    pad = 60  # white quiet zone kept around the marker area [px]
    crop = ["-x", str(bx - pad), "-y", str(by - pad), "-W", str(bw + 2 * pad), "-H", str(bh + 2 * pad)]
    subprocess.run(["pdftoppm", "-r", str(DPI), *crop, "-gray", "-png", str(pdf), str(tmp_path / "r")], check=True)
    gray = np.asarray(Image.open(next(tmp_path.glob("r*.png"))).convert("L"))
    assert gray.shape == (bh + 2 * pad, bw + 2 * pad)
    # the rasterised page has the board exactly where the PNG has it: compare pixels (poppler anti-aliases edges)
    png_crop = np.asarray(printed.image.convert("L"))[by - pad : by + bh + pad, bx - pad : bx + bw + pad]
    assert np.mean(np.abs(gray.astype(int) - png_crop) > 128) < 0.01
    det = detect.detect_markers(gray, printed.spec.dictionary)
    assert sorted(det.ids.tolist()) == printed.spec.ids
    edges_mm = np.linalg.norm(det.corners_px - np.roll(det.corners_px, -1, axis=1), axis=2) * 25.4 / DPI
    assert np.abs(edges_mm - printed.marker_edge_mm).max() < EDGE_TOL_MM


@pytest.mark.slow
def test_pdf_reproducible_with_fixed_date(printed_pages: dict[str, printing.PrintedBoard]) -> None:
    from datetime import datetime, timezone

    printed = printed_pages["coarse-3x3-arm2"]
    when = datetime(2026, 12, 12, tzinfo=timezone.utc)
    a, b = printing.pdf_bytes(printed, created=when), printing.pdf_bytes(printed, created=when)
    assert a == b and b"/CreationDate (D:20261212000000Z)" in a
    assert "exocal board coarse-3x3-arm2".encode("utf-16-be") in a  # PDF title (UTF-16) names the preset


def test_a_marker_too_small_for_the_dpi_is_refused_naming_the_dpi_it_needs():
    from exocal.errors import BoardError

    tiny = boards.load_board("even-larger-4x4").model_copy(
        update={"marker_length_m": 0.001, "marker_separation_m": 0.0001}
    )
    with pytest.raises(
        BoardError, match=r"marker edge 1.00 mm is 6 px at 150 dpi: expected at least 24 px .* raise `dpi` to 610"
    ):
        printing.render_page(tiny, "a4", 150)


def test_the_png_or_json_beside_the_pdf_being_a_folder_is_refused_before_any_file(tmp_path):
    from exocal.errors import BoardError

    (tmp_path / "a.png").mkdir()
    with pytest.raises(BoardError, match=r"a.png beside it is a folder"):
        printing.plan_outputs(boards.load_board("even-larger-4x4"), tmp_path / "a.pdf")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]


def test_the_caliper_tolerance_is_half_a_percent_and_at_most_half_a_millimetre():
    assert printing.tolerance_mm(14.62) == pytest.approx(0.0731)  # a 97 % print (14.18 mm) fails it
    assert printing.tolerance_mm(100.0) == 0.5 and printing.tolerance_mm(250.0) == 0.5
