"""io: one-line load errors naming file and dotted field path; atomic writes."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from exocal.errors import ExocalError, InputFileError, OutputPathError
from exocal.schema import BoardSpec, CaptureManifest
from exocal.schema import json_io as xio

CAPTURE = {
    "format": "exocal.capture/1",
    "mode": "eye_to_hand",
    "board": "hand-4x2",
    "camera": {"image_size": [640, 480]},
    "frames": [
        {"image": "frames/000.png", "T_hand_in_world": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}
    ],
}


def test_load_model_ok(tmp_path: Path) -> None:
    p = tmp_path / "capture.json"
    p.write_text(json.dumps(CAPTURE))
    assert xio.load_model(CaptureManifest, p).frames[0].image == "frames/000.png"


def test_validation_error_names_file_and_dotted_field(tmp_path: Path) -> None:
    bad = json.loads(json.dumps(CAPTURE))
    bad["frames"][0]["T_hand_in_world"][0][0] = 2.0
    p = tmp_path / "capture.json"
    p.write_text(json.dumps(bad))
    with pytest.raises(InputFileError) as exc:
        xio.load_model(CaptureManifest, p)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}: not a valid CaptureManifest: field 'frames.0.T_hand_in_world'")
    assert "rigid transform" in msg
    assert exc.value.path == p and isinstance(exc.value, ExocalError)


def test_a_file_of_another_exocal_format_is_named_as_such(tmp_path: Path) -> None:
    """A capture.json given where a calibration.json belongs: the message says which file it is, not 75 missing
    fields; a format the model also declares but in another version is caught the same way."""
    from exocal.schema import CalibrationResult

    p = tmp_path / "capture.json"
    p.write_text(json.dumps(CAPTURE))
    with pytest.raises(InputFileError) as exc:
        xio.load_model(CalibrationResult, p)
    assert str(exc.value) == f"{p}: is an exocal.capture/1 file; expected exocal.calibration/1 (a CalibrationResult)"
    p.write_text(json.dumps({**CAPTURE, "format": "exocal.capture/2"}))
    with pytest.raises(InputFileError, match=r"is an exocal\.capture/2 file; expected exocal\.capture/1"):
        xio.load_model(CaptureManifest, p)
    p.write_text(json.dumps({**CAPTURE, "format": "something/1"}))  # not an exocal format: the field's own error
    with pytest.raises(InputFileError, match="not a valid CaptureManifest: field 'format'"):
        xio.load_model(CaptureManifest, p)


def test_more_errors_counted_on_one_line(tmp_path: Path) -> None:
    p = tmp_path / "board.json"
    p.write_text(json.dumps({"dictionary": "DICT_6X6_250", "markers_x": "x", "markers_y": 0, "ids": []}))
    with pytest.raises(InputFileError) as exc:
        xio.load_model(BoardSpec, p)
    msg = str(exc.value)
    assert "\n" not in msg and "field 'markers_x'" in msg and "more)" in msg


def test_missing_not_a_file_and_invalid_json(tmp_path: Path) -> None:
    missing = tmp_path / "nope.json"
    assert _load_error(missing) == f"{missing}: file not found"
    assert _load_error(tmp_path) == f"{tmp_path}: is not a file"
    p = tmp_path / "broken.json"
    p.write_text('{\n  "a": 1,\n  "b": \n}')
    assert _load_error(p).startswith(f"{p}: invalid JSON at line 4 column 1")
    p.write_bytes(b"\xff\xfe\x00garbage")
    assert "cannot read" in _load_error(p)


def _load_error(path: Path) -> str:
    with pytest.raises(InputFileError) as exc:
        xio.load_model(BoardSpec, path)
    return str(exc.value)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_atomic_write_bytes_and_save_model(tmp_path: Path) -> None:
    out = tmp_path / "new" / "deep" / "a.bin"
    xio.atomic_write_bytes(out, b"one")
    xio.atomic_write_bytes(out, b"two")
    assert out.read_bytes() == b"two"
    assert _leftovers(out.parent) == []
    board = BoardSpec(
        dictionary="DICT_4X4_50", markers_x=1, markers_y=1, marker_length_m=0.1, marker_separation_m=0.01, ids=[3]
    )
    xio.save_model(board, tmp_path / "b.json")
    assert xio.load_model(BoardSpec, tmp_path / "b.json") == board
    assert (tmp_path / "b.json").read_text().endswith("}\n")


def test_atomic_write_uses_umask_permissions(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        xio.atomic_write_text(tmp_path / "p.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "p.txt").stat().st_mode & 0o777 == 0o644


def test_atomic_write_bytes_failure_keeps_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "keep.txt"
    out.write_text("original")

    def boom(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(xio.os, "replace", boom)
    with pytest.raises(OutputPathError, match=r"keep.txt: cannot write: disk full"):
        xio.atomic_write_bytes(out, b"new")
    assert out.read_text() == "original"
    assert _leftovers(tmp_path) == []


def test_atomic_write_with(tmp_path: Path) -> None:
    out = tmp_path / "img.png"
    out.write_bytes(b"old")
    xio.atomic_write_with(out, lambda p: p.write_bytes(b"new"))
    assert out.read_bytes() == b"new" and _leftovers(tmp_path) == []

    def half_then_fail(p: Path) -> None:
        p.write_bytes(b"partial")
        raise RuntimeError("encoder crashed")

    with pytest.raises(RuntimeError, match="encoder crashed"):
        xio.atomic_write_with(out, half_then_fail)
    assert out.read_bytes() == b"new" and _leftovers(tmp_path) == []
    with pytest.raises(OutputPathError, match="writer produced no file"):
        xio.atomic_write_with(out, lambda p: None)  # e.g. cv2.imwrite returning False
    assert out.read_bytes() == b"new"


def test_check_output_folder_cases(tmp_path: Path) -> None:
    xio.check_output_folder(tmp_path / "new" / "deeper", "--out X")  # creatable: fine, creates nothing
    assert not (tmp_path / "new").exists()
    xio.check_output_folder(tmp_path, "--out X")  # existing writable folder
    assert _leftovers(tmp_path) == []
    f = tmp_path / "file.txt"
    f.write_text("x")
    with pytest.raises(OutputPathError, match=r"^--out X: .*file.txt exists and is not a folder"):
        xio.check_output_folder(f, "--out X")
    with pytest.raises(OutputPathError, match=r"^--out X: cannot create the folder .*: .*file.txt is a file"):
        xio.check_output_folder(f / "a" / "b", "--out X")
    with pytest.raises(OutputPathError, match=r"^--out X: cannot write in /proc"):
        xio.check_output_folder(Path("/proc/exocal-nope"), "--out X")


def test_check_output_folder_uses_the_probe(tmp_path: Path) -> None:
    seen: list[Path] = []

    def refuse(folder: Path) -> None:
        seen.append(folder)
        raise PermissionError(13, "Permission denied")

    with pytest.raises(OutputPathError, match=r"cannot write in .* \(Permission denied\); expected a writable folder"):
        xio.check_output_folder(tmp_path / "a" / "b", "--out X", probe=refuse)
    assert seen == [tmp_path]  # the nearest existing folder is the one probed


def test_a_misspelt_field_and_a_short_list_read_plainly(tmp_path: Path) -> None:
    from exocal.schema import StationConfig

    arm = {"name": "arm1", "side": "right", "board": "coarse-3x3-arm1",
           "board_in_base": {"xyz_m": [0.1, 0.0, 0.0], "rpy_rad": [0, 0, 0]}}  # fmt: skip
    p = tmp_path / "station.json"
    for pose, expect in (
        ({"xyz_m": [0.1, 0.0, 0.0], "rpy_deg": [0, 0, 0]},
         "field 'arms.0.board_in_base.rpy_deg' is not a field here (expected 'rpy_rad')"),
        ({"xyz_m": [0.1, 0.0], "rpy_rad": [0, 0, 0]}, "field 'arms.0.board_in_base.xyz_m': expected 3 items, got 2"),
    ):  # fmt: skip
        p.write_text(
            json.dumps({"format": "exocal.station/1", "world": "arm1", "arms": [{**arm, "board_in_base": pose}]})
        )
        with pytest.raises(InputFileError) as exc:
            xio.load_model(StationConfig, p)
        assert expect in str(exc.value)
    p.write_text(json.dumps({"format": "exocal.station/1", "world": "arm1", "arms": [{**arm, "mirror_x": "yes"}]}))
    with pytest.raises(InputFileError, match=r"field 'arms\.0\.mirror_x': Input should be a valid boolean"):
        xio.load_model(StationConfig, p)  # "yes" would have mirrored the mount without a word


def test_an_unknown_field_is_paired_only_with_a_missing_one_it_resembles() -> None:
    """The hint names the misspelling (xyz_mm for xyz_m), never any unknown field beside any missing one; a short list
    still counts the other errors."""
    from pydantic import ValidationError

    from exocal.schema import ArmConfig
    from exocal.schema.station import PoseXyzRpy

    def msg(model: type, data: dict) -> str:
        with pytest.raises(ValidationError) as exc:
            model.model_validate(data)
        return xio.validation_message(exc.value)

    assert (  # the other slip of the two counted, not the misspelling itself
        msg(PoseXyzRpy, {"xyz_mm": [0, 0, 0], "rpy_deg": [0, 0, 0]})
        == "field 'xyz_mm' is not a field here (expected 'xyz_m') (+2 more)"
    )
    assert msg(PoseXyzRpy, {"xyz_m": [0, 0, 0], "rpy_deg": [0, 0, 0]}) == (
        "field 'rpy_deg' is not a field here (expected 'rpy_rad')"
    )
    pose = {"xyz_m": [0, 0, 0], "rpy_rad": [0, 0, 0]}
    unrelated = msg(ArmConfig, {"name": "a", "board": "b", "board_in_base": pose, "comment": "hi"})
    assert unrelated.startswith("field 'side': Field required")  # 'comment' is not a misspelt 'side'
    assert msg(PoseXyzRpy, {"xyz_m": [0, 0], "rpy_rad": [0, 0]}) == "field 'xyz_m': expected 3 items, got 2 (+1 more)"
