"""industrial_calibration's target finders and intrinsics to exocal boards and K."""

from __future__ import annotations

from pathlib import Path

import pytest

from exocal import boards
from exocal.errors import InputFileError
from exocal.files.importers.industrial_calibration import board_from_finder, camera_matrix, dictionary_name

WHERE = Path("cal_data.yaml")


def test_dictionary_numbers_are_opencvs() -> None:
    assert dictionary_name(10, WHERE) == "DICT_6X6_250"
    assert dictionary_name(0, WHERE) == "DICT_4X4_50"
    assert dictionary_name("DICT_5X5_100", WHERE) == "DICT_5X5_100"
    with pytest.raises(InputFileError, match="not an OpenCV dictionary number"):
        dictionary_name(999, WHERE)


@pytest.mark.parametrize(("rows", "legacy"), [(7, False), (6, True)])
def test_charuco_finder(rows: int, legacy: bool) -> None:
    finder = {
        "type": "CharucoGridTargetFinder",
        "rows": rows,
        "cols": 5,
        "chessboard_dim": 0.036195,
        "aruco_marker_dim": 0.018256,
        "dictionary": 10,
    }
    spec = boards.load_board(boards.board_from_dict(board_from_finder(finder, WHERE), "test"))
    assert spec.kind == "charuco" and (spec.squares_x, spec.squares_y) == (5, rows)
    assert spec.legacy_pattern is legacy  # industrial_calibration's OpenCV < 4.6 layout of even-row boards
    assert spec.ids == list(range(5 * rows // 2))


def test_aruco_grid_finder() -> None:
    finder = {"type": "ArucoGridTargetFinder", "rows": 2, "cols": 3, "aruco_marker_dim": 0.05, "marker_gap": 0.01}
    with pytest.raises(InputFileError, match=r"dictionary': missing \(needed by ArucoGridTargetFinder\)"):
        board_from_finder(finder, WHERE)
    spec = boards.board_from_dict(board_from_finder({**finder, "dictionary": 0}, WHERE), "test")
    assert (spec.kind, spec.markers_x, spec.markers_y, spec.ids) == ("grid", 3, 2, [0, 1, 2, 3, 4, 5])


def test_intrinsics_need_all_four() -> None:
    assert camera_matrix({"fx": 1.0, "fy": 2.0, "cx": 3.0, "cy": 4.0}, WHERE) == [[1, 0, 3], [0, 2, 4], [0, 0, 1]]
    with pytest.raises(InputFileError, match="expected fx, fy, cx, cy"):
        camera_matrix({"fx": 1.0}, WHERE)
