"""ChArUco boards: the spec (kind, defaults, refused fields), presets, geometry in the exocal board frame."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from exocal import boards
from exocal.boards import charuco
from exocal.errors import BoardError
from exocal.geometry import conventions, se3
from exocal.schema import BoardSpec

TOL_M = 1e-12
SPEC = {
    "kind": "charuco",
    "dictionary": "DICT_6X6_250",
    "squares_x": 5,
    "squares_y": 7,
    "square_length_m": 0.036195,
    "marker_length_m": 0.018256,
}


def test_kind_defaults_to_grid_and_charuco_ids_default_to_opencv_order() -> None:
    grid = boards.load_board("hand-4x2")
    assert grid.kind == "grid" and "kind" not in grid.model_dump() and "squares_x" not in grid.model_dump()
    spec = BoardSpec.model_validate(SPEC)
    assert spec.ids == list(range(17)) and spec.legacy_pattern is False
    dumped = spec.model_dump(mode="json")
    assert dumped["kind"] == "charuco" and "markers_x" not in dumped and "marker_separation_m" not in dumped
    assert BoardSpec.model_validate(dumped) == spec
    assert BoardSpec.model_validate({**SPEC, "ids": list(range(100, 117))}).ids[0] == 100


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"markers_x": 3}, "markers_x belong to the other board kind"),
        ({"marker_separation_m": 0.001}, "marker_separation_m belong to the other board kind"),
        ({"square_length_m": None}, "charuco board needs square_length_m"),
        ({"marker_length_m": 0.04}, "must be smaller than square_length_m"),
        ({"squares_x": 1}, "greater than or equal to 2"),
    ],
)
def test_invalid_charuco_specs_say_why(change: dict[str, object], message: str) -> None:
    data = {k: v for k, v in {**SPEC, **change}.items() if v is not None}
    with pytest.raises(ValidationError, match=message):
        BoardSpec.model_validate(data)


def test_grid_spec_refuses_charuco_fields() -> None:
    data = boards.load_board("hand-4x2").model_dump() | {"squares_x": 4}
    with pytest.raises(ValidationError, match="squares_x belong to the other board kind"):
        BoardSpec.model_validate(data)


def test_check_board_counts_charuco_markers() -> None:
    with pytest.raises(BoardError, match="5x7 ChArUco board has 17 markers and needs 17 ids, got 3"):
        boards.check_board(BoardSpec.model_validate({**SPEC, "ids": [0, 1, 2]}))
    with pytest.raises(BoardError, match=r"outside DICT_6X6_250"):
        boards.check_board(BoardSpec.model_validate({**SPEC, "ids": list(range(240, 257))}))


def test_presets_match_issue() -> None:
    real = boards.load_board("charuco-5x7-36mm")
    assert (real.kind, real.dictionary, real.squares_x, real.squares_y) == ("charuco", "DICT_6X6_250", 5, 7)
    assert (real.square_length_m, real.marker_length_m, real.legacy_pattern) == (0.036195, 0.018256, False)
    assert boards.spec_json(real) == (boards.BOARDS_DIR / "charuco-5x7-36mm.json").read_text()
    a4 = boards.load_board("charuco-a4-6x8-25mm")
    assert boards.extent_m(a4) == pytest.approx((0.150, 0.200), abs=TOL_M)


@pytest.mark.parametrize("name", ["charuco-5x7-36mm", "charuco-a4-6x8-25mm"])
def test_geometry_centred_y_up_and_opencv_order(name: str) -> None:
    spec = boards.load_board(name)
    geo = boards.geometry(spec)
    w, h = boards.extent_m(spec)
    sq = float(spec.square_length_m or 0)
    pts = geo.points
    assert pts.shape == (charuco.n_chessboard_corners(spec), 3)
    np.testing.assert_allclose(pts.mean(axis=0), 0.0, atol=TOL_M)
    np.testing.assert_allclose(pts[0], [-w / 2 + sq, h / 2 - sq, 0.0], atol=TOL_M)  # top-left inner corner
    np.testing.assert_allclose(pts[1] - pts[0], [sq, 0, 0], atol=TOL_M)  # id + 1: to the right
    assert spec.squares_x is not None
    np.testing.assert_allclose(pts[spec.squares_x - 1] - pts[0], [0, -sq, 0], atol=TOL_M)  # next row: below
    np.testing.assert_allclose(geo.all_corners.mean(axis=0), 0.0, atol=TOL_M)  # centre of the markers too
    L = spec.marker_length_m
    for c in geo.corners_by_id.values():  # TL, TR, BR, BL as printed
        np.testing.assert_allclose(c[1] - c[0], [L, 0, 0], atol=TOL_M)
        np.testing.assert_allclose(c[2] - c[1], [0, -L, 0], atol=TOL_M)
    # the same points as OpenCV's CharucoBoard through the one conversion (float32 there)
    cv = boards.cv_board(spec)
    T = np.diag([1.0, -1.0, -1.0, 1.0])
    T[:2, 3] = [-w / 2, h / 2]
    cv_pts = np.asarray(cv.getChessboardCorners(), dtype=np.float64) @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(pts, cv_pts, atol=1e-7)
    np.testing.assert_allclose(geo.object_points(np.array([3, 0])), pts[[3, 0]], atol=0)
    np.testing.assert_allclose(boards.geometry(spec, scale=1.02).points, pts * 1.02, atol=TOL_M)


def test_board_image_detects_with_opencv_in_our_frame() -> None:
    spec = boards.load_board("charuco-a4-6x8-25mm")
    px_per_m = 4000.0
    img = cv2.copyMakeBorder(boards.board_image(spec, px_per_m), 40, 40, 40, 40, cv2.BORDER_CONSTANT, value=255)
    corners, ids, _, _ = cv2.aruco.CharucoDetector(boards.cv_board(spec)).detectBoard(img)
    assert ids is not None and len(ids) == 35
    w, h = boards.extent_m(spec)
    pts = boards.geometry(spec).points[np.asarray(ids).reshape(-1)]
    expected = np.column_stack([(pts[:, 0] + w / 2) * px_per_m + 40 - 0.5, (h / 2 - pts[:, 1]) * px_per_m + 40 - 0.5])
    np.testing.assert_allclose(np.asarray(corners).reshape(-1, 2), expected, atol=0.3)


def test_charuco_ids_count_towards_disjoint_rule() -> None:
    charuco_board = boards.load_board("charuco-5x7-36mm")
    grid = BoardSpec(
        dictionary="DICT_6X6_250",
        markers_x=2,
        markers_y=1,
        marker_length_m=0.02,
        marker_separation_m=0.002,
        ids=[16, 17],
    )
    with pytest.raises(BoardError, match=r"share marker ids 16..16"):
        boards.check_disjoint({"hand": charuco_board, "base": grid})
    with pytest.raises(BoardError, match="share marker ids"):
        boards.check_disjoint({"a": charuco_board, "b": boards.load_board("charuco-a4-6x8-25mm")})
    boards.check_disjoint({"hand": charuco_board, "base": boards.load_board("large-6x6")})


def _reference_marker_corners(spec: BoardSpec, board: cv2.aruco.CharucoBoard) -> dict[int, np.ndarray]:
    """charuco.marker_corners marker by marker, each with its own board-frame transform."""
    _, _, length = charuco.squares(spec)
    half = spec.marker_length_m / 2.0
    offsets = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    out = {}
    for marker_id, c in zip(np.asarray(board.getIds()).reshape(-1), board.getObjPoints(), strict=True):
        square = np.floor(np.asarray(c, dtype=np.float64)[:, :2].mean(axis=0) / length)
        xy = (square + 0.5) * length + offsets
        T = conventions.T_cvboard_in_board(*charuco.extent_m(spec))
        out[int(marker_id)] = se3.transform_points(T, np.column_stack([xy, np.zeros(4)]))
    return out


@pytest.mark.parametrize(
    "spec",
    [
        boards.load_board("charuco-5x7-36mm"),
        boards.load_board("charuco-a4-6x8-25mm"),
        BoardSpec.model_validate({**SPEC, "squares_x": 8, "squares_y": 5, "legacy_pattern": True}),
        BoardSpec.model_validate({**SPEC, "ids": list(range(40, 57))}),
    ],
)
def test_marker_corners_equal_the_marker_by_marker_form(spec: BoardSpec) -> None:
    board = boards.cv_charuco_board(spec)
    fast, ref = charuco.marker_corners(spec, board), _reference_marker_corners(spec, board)
    assert list(fast) == list(ref) == list(spec.ids)
    for i in ref:
        np.testing.assert_array_equal(fast[i], ref[i])
