"""`exocal print-board`: exit codes, one-line messages, outputs written only on success."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from exocal import boards
from exocal.cli.app import app
from exocal.vision import detect

runner = CliRunner()
DPI = 300  # the 600 dpi accuracy is tested in test_printing; this keeps the CLI tests fast
EDGE_TOL_MM = 0.5 * 25.4 / DPI + 0.01  # half a pixel of rounding plus detection noise [mm]


def _message(result: object) -> str:
    out = getattr(result, "stderr", "") or getattr(result, "output", "")
    return str(out).strip()


def test_preset_writes_pdf_png_and_spec(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "hand.pdf"
    result = runner.invoke(app, ["print-board", "hand-4x2", "--out", str(out), "--dpi", str(DPI), "--page", "letter"])
    assert result.exit_code == 0, _message(result)
    assert out.read_bytes().startswith(b"%PDF-")
    spec = boards.load_board("hand-4x2")
    assert (tmp_path / "sub" / "hand.json").read_text() == boards.spec_json(spec)
    im = Image.open(tmp_path / "sub" / "hand.png")
    assert im.info["dpi"][0] == pytest.approx(DPI, abs=0.01)
    gray = np.asarray(im.convert("L"))
    det = detect.detect_markers(gray, spec.dictionary)
    assert sorted(det.ids.tolist()) == spec.ids
    edges_mm = np.linalg.norm(det.corners_px - np.roll(det.corners_px, -1, axis=1), axis=2) * 25.4 / DPI
    assert np.abs(edges_mm - spec.marker_length_m * 1000).max() < EDGE_TOL_MM
    assert "40.00 mm" in result.output
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == ["hand.json", "hand.pdf", "hand.png"]


def test_board_spec_path_and_identical_spec_not_rewritten(tmp_path: Path) -> None:
    spec_path = tmp_path / "mine.json"
    spec = boards.load_board("coarse-3x3-arm2").model_copy(update={"name": "mine"})
    spec_path.write_text(boards.spec_json(spec))
    before = spec_path.stat().st_mtime_ns
    result = runner.invoke(app, ["print-board", str(spec_path), "--out", str(tmp_path / "mine.pdf"), "--dpi", "150"])
    assert result.exit_code == 0, _message(result)
    assert spec_path.stat().st_mtime_ns == before
    assert (tmp_path / "mine.png").is_file() and "unchanged" in result.output


def test_unknown_preset_lists_valid_ones_and_writes_nothing(tmp_path: Path) -> None:
    result = runner.invoke(app, ["print-board", "large-7x7", "--out", str(tmp_path / "x.pdf")])
    assert result.exit_code == 1
    msg = _message(result)
    assert len(msg.splitlines()) == 1
    assert "unknown board 'large-7x7'" in msg
    for name in boards.preset_names():
        assert name in msg
    assert list(tmp_path.iterdir()) == []


def test_too_large_board_refused(tmp_path: Path) -> None:
    spec = {
        "dictionary": "DICT_6X6_250",
        "markers_x": 10,
        "markers_y": 10,
        "marker_length_m": 0.05,
        "marker_separation_m": 0.005,
        "ids": list(range(100)),
    }
    (tmp_path / "big.json").write_text(json.dumps(spec))
    out = tmp_path / "out" / "big.pdf"
    result = runner.invoke(app, ["print-board", str(tmp_path / "big.json"), "--out", str(out), "--page", "a4"])
    assert result.exit_code == 1
    msg = _message(result)
    assert len(msg.splitlines()) == 1
    assert "545.0 x 545.0 mm" in msg and "a4" in msg and "split" in msg
    assert not (tmp_path / "out").exists()


def test_malformed_board_spec_names_file_and_field(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"dictionary": "DICT_6X6_250", "markers_x": "three", "markers_y": 3, "ids": []}))
    result = runner.invoke(app, ["print-board", str(bad), "--out", str(tmp_path / "o.pdf")])
    assert result.exit_code == 1
    msg = _message(result)
    assert len(msg.splitlines()) == 1
    assert "bad.json" in msg and "markers_x" in msg and "BoardSpec" in msg
    bad.write_text("{not json")
    result = runner.invoke(app, ["print-board", str(bad), "--out", str(tmp_path / "o.pdf")])
    assert result.exit_code == 1 and "invalid JSON at line 1" in _message(result)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]


def test_bad_page_dictionary_and_suffix(tmp_path: Path) -> None:
    result = runner.invoke(app, ["print-board", "hand-4x2", "--out", str(tmp_path / "o.pdf"), "--page", "a5"])
    assert result.exit_code == 1 and "a4, letter, a3" in _message(result)
    result = runner.invoke(app, ["print-board", "hand-4x2", "--out", str(tmp_path / "o.png")])
    assert result.exit_code == 1 and ".pdf" in _message(result)
    spec = boards.load_board("hand-4x2").model_dump(mode="json") | {"dictionary": "DICT_7X7_9"}
    (tmp_path / "d.json").write_text(json.dumps(spec))
    result = runner.invoke(app, ["print-board", str(tmp_path / "d.json"), "--out", str(tmp_path / "o.pdf")])
    assert result.exit_code == 1 and "DICT_6X6_250" in _message(result)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.json"]


def test_source_date_epoch_makes_identical_pdfs(tmp_path: Path) -> None:
    env = {"SOURCE_DATE_EPOCH": "1797033600"}  # 2026-12-12T00:00:00Z
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}" / "b.pdf"
        result = runner.invoke(app, ["print-board", "large-6x6", "--out", str(out), "--dpi", "150"], env=env)
        assert result.exit_code == 0, _message(result)
        outs.append(out.read_bytes())
    assert outs[0] == outs[1] and b"D:20261212000000Z" in outs[0]


def test_charuco_preset_prints_at_scale_and_detects(tmp_path: Path) -> None:
    out = tmp_path / "ch.pdf"
    result = runner.invoke(app, ["print-board", "charuco-a4-6x8-25mm", "--out", str(out), "--dpi", str(DPI)])
    assert result.exit_code == 0, _message(result)
    assert out.read_bytes().startswith(b"%PDF-") and "a black square must measure 25.00 mm" in result.output
    spec = boards.load_board("charuco-a4-6x8-25mm")
    assert boards.load_board(tmp_path / "ch.json") == spec
    gray = np.asarray(Image.open(tmp_path / "ch.png").convert("L"))
    obs, _ = detect.detect_board(gray, spec)
    assert obs.n_corners == 35 and obs.n_markers == 24
    # neighbouring chessboard corners one square apart on paper
    pts = obs.image_points_px[np.argsort(obs.ids)]
    step_mm = np.linalg.norm(np.diff(pts.reshape(7, 5, 2), axis=1), axis=2) * 25.4 / DPI
    assert np.abs(step_mm - 25.0).max() < 25.4 / DPI + 0.01  # each corner rounded to whole pixels
    too_big = runner.invoke(app, ["print-board", "charuco-5x7-36mm", "--out", str(tmp_path / "big.pdf")])
    assert too_big.exit_code == 1 and "use --page a3" in _message(too_big) and not (tmp_path / "big.pdf").exists()


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _one_error_line(result: object) -> str:
    assert getattr(result, "exit_code", None) == 1, _message(result)
    assert isinstance(getattr(result, "exception", None), SystemExit)
    msg = _message(result)
    assert "Traceback" not in msg
    lines = [ln for ln in msg.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), msg
    return lines[0]


def test_out_under_a_regular_file_is_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / "board.pdf.d"
    blocker.write_text("not a folder")
    out = blocker / "hand.pdf"
    line = _one_error_line(runner.invoke(app, ["print-board", "hand-4x2", "--out", str(out), "--dpi", str(DPI)]))
    assert f"--out {out}" in line and f"{blocker} exists and is not a folder" in line
    assert blocker.read_text() == "not a folder"


def test_read_only_out_is_one_line_and_keeps_previous_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Injected check: root ignores permission bits, so the OS refusal is simulated at the probe."""
    import exocal.schema.json_io as json_io

    out = tmp_path / "hand.pdf"
    ok = runner.invoke(app, ["print-board", "hand-4x2", "--out", str(out), "--dpi", str(DPI)])
    assert ok.exit_code == 0, _message(ok)
    before = _files(tmp_path)

    def refuse(folder: Path) -> None:
        raise PermissionError(13, "Permission denied", str(folder))

    monkeypatch.setattr(json_io, "_probe_writable", refuse)
    line = _one_error_line(runner.invoke(app, ["print-board", "hand-4x2", "--out", str(out), "--dpi", str(DPI)]))
    assert f"--out {out}: cannot write in {tmp_path} (Permission denied)" in line
    assert _files(tmp_path) == before


def test_out_under_proc_is_unwritable_even_for_root() -> None:
    out = Path("/proc/exocal-test/hand.pdf")
    line = _one_error_line(runner.invoke(app, ["print-board", "hand-4x2", "--out", str(out), "--dpi", str(DPI)]))
    assert "cannot write in /proc" in line


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root ignores permission bits (chmod)")
def test_read_only_out_by_permissions(tmp_path: Path) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "hand.pdf").write_bytes(b"%PDF-old")
    folder.chmod(0o555)
    try:
        result = runner.invoke(app, ["print-board", "hand-4x2", "--out", str(folder / "hand.pdf"), "--dpi", str(DPI)])
    finally:
        folder.chmod(0o755)
    assert "cannot write in" in _one_error_line(result)
    assert _files(folder) == {"hand.pdf": b"%PDF-old"}


def test_list_shows_every_preset_with_use_and_size(monkeypatch: pytest.MonkeyPatch) -> None:
    from exocal import boards
    from exocal.boards.catalog import PRESET_USES, preset_rows
    from exocal.cli import ui

    assert set(PRESET_USES) == set(boards.preset_names())  # no preset without a described use
    # a wide terminal: the console (made at import) read its width then, whatever ran before in this process
    monkeypatch.setattr(ui.console, "_width", 220)
    result = runner.invoke(app, ["print-board", "--list"], env={"COLUMNS": "220"})
    assert result.exit_code == 0, result.output
    for row in preset_rows():
        assert row.name in result.output and f"{row.marker_mm:.2f} mm" in result.output
    assert "hand board for hand-eye" in result.output and "93.5 x 93.5 mm" in result.output


def test_no_board_without_list_is_one_line() -> None:
    result = runner.invoke(app, ["print-board"])
    assert result.exit_code == 1
    assert "needs BOARD and --out" in result.output and "--list" in result.output


def test_a_dpi_out_of_range_names_the_flag(tmp_path: Path) -> None:
    r = runner.invoke(app, ["print-board", "hand-4x2", "--out", str(tmp_path / "b.pdf"), "--dpi", "100"])
    assert r.exit_code == 1 and r.output.strip() == "error: --dpi 100 is outside 150..2400 dots per inch"
    assert not any(tmp_path.iterdir())
