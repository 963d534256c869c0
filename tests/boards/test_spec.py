"""boards: the SPEC section 3 presets, board-frame geometry, and id collisions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from exocal import boards
from exocal.errors import BoardError, InputFileError
from exocal.schema import BoardSpec
from exocal.vision import detect

TOL_M = 1e-12
BASE = 0.095 / 6.5  # SPEC: large-6x6 marker edge [m]
COARSE = 2 * BASE
COARSE_EDGE = 3 * COARSE + 2 * COARSE / 10  # SPEC: 0.09354 m
EXPECTED = {  # name: (markers_x, markers_y, marker_length_m, separation_m, ids)
    "large-6x6": (6, 6, BASE, BASE / 10, list(range(136, 172))),
    "coarse-3x3-arm1": (3, 3, COARSE, COARSE / 10, list(range(217, 226))),
    "coarse-3x3-arm2": (3, 3, COARSE, COARSE / 10, list(range(226, 235))),
    "even-larger-4x4": (4, 4, 1.5 * COARSE_EDGE / 4.3, 1.5 * COARSE_EDGE / 43, list(range(226, 242))),
    "hand-4x2": (4, 2, 0.040, 0.004, list(range(242, 250))),
}


CHARUCO = {  # name: (squares_x, squares_y, square_length_m, marker_length_m)
    "charuco-5x7-36mm": (5, 7, 0.036195, 0.018256),
    "charuco-a4-6x8-25mm": (6, 8, 0.025, 0.019),
}


def test_preset_names() -> None:
    assert boards.preset_names() == sorted([*EXPECTED, *CHARUCO])


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_presets_match_spec(name: str) -> None:
    spec = boards.load_board(name)
    nx, ny, length, sep, ids = EXPECTED[name]
    assert (spec.name, spec.dictionary, spec.markers_x, spec.markers_y) == (name, "DICT_6X6_250", nx, ny)
    assert spec.marker_length_m == pytest.approx(length, abs=TOL_M)
    assert spec.marker_separation_m == pytest.approx(sep, abs=TOL_M)
    assert spec.ids == ids
    assert boards.spec_json(spec) == (boards.BOARDS_DIR / f"{name}.json").read_text()


def test_coarse_edge_is_spec_value() -> None:
    w, h = boards.extent_m(boards.load_board("coarse-3x3-arm1"))
    assert w == pytest.approx(0.09354, abs=5e-6) and h == pytest.approx(w, abs=TOL_M)
    assert boards.extent_m(boards.load_board("hand-4x2")) == pytest.approx((0.172, 0.084), abs=TOL_M)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_geometry_centred_y_up_aruco_order(name: str) -> None:
    spec = boards.load_board(name)
    geo = boards.geometry(spec)
    w, h = boards.extent_m(spec)
    c = geo.all_corners
    assert c.shape == (4 * len(spec.ids), 3)
    np.testing.assert_allclose(c.mean(axis=0), 0.0, atol=TOL_M)
    np.testing.assert_allclose(c.min(axis=0), [-w / 2, -h / 2, 0.0], atol=TOL_M)
    np.testing.assert_allclose(c.max(axis=0), [w / 2, h / 2, 0.0], atol=TOL_M)
    first = geo.corners_by_id[spec.ids[0]]  # the top-left marker as printed
    np.testing.assert_allclose(first[0], [-w / 2, h / 2, 0.0], atol=TOL_M)
    L = spec.marker_length_m
    for corners in geo.corners_by_id.values():  # TL, TR, BR, BL: x right, y up
        np.testing.assert_allclose(corners[1] - corners[0], [L, 0, 0], atol=TOL_M)
        np.testing.assert_allclose(corners[2] - corners[1], [0, -L, 0], atol=TOL_M)
        np.testing.assert_allclose(corners[3] - corners[2], [-L, 0, 0], atol=TOL_M)
    # the second id is to the right of the first; the id one row down is below it
    second = geo.corners_by_id[spec.ids[1]]
    below = geo.corners_by_id[spec.ids[spec.markers_x]] if spec.markers_y > 1 else None
    assert second[0, 0] > first[0, 0] and second[0, 1] == pytest.approx(first[0, 1])
    if below is not None:
        assert below[0, 1] < first[0, 1] and below[0, 0] == pytest.approx(first[0, 0])
    ids = np.array(spec.ids[::-1][:3])
    np.testing.assert_allclose(geo.object_points(ids), np.concatenate([geo.corners_by_id[i] for i in ids]))
    np.testing.assert_allclose(boards.geometry(spec, scale=1.01).all_corners, c * 1.01, atol=TOL_M)


def test_board_image_top_left_is_first_id_and_size() -> None:
    spec = boards.load_board("hand-4x2")
    px_per_m = 5000.0
    img = boards.board_image(spec, px_per_m)
    assert img.dtype == np.uint8 and img.shape == (round(0.084 * px_per_m), round(0.172 * px_per_m))
    assert img[0, 0] == 0 and img[-1, -1] == 0  # no margin: corners are marker borders
    canvas = np.full((img.shape[0] + 100, img.shape[1] + 100), 255, np.uint8)
    canvas[50:-50, 50:-50] = img
    det = detect.detect_markers(canvas, spec.dictionary)
    top_left = det.ids[np.argmin(det.corners_px[:, 0].sum(axis=1))]
    assert int(top_left) == spec.ids[0]
    tl_corner = det.corners_px[det.ids == spec.ids[0]][0, 0]
    np.testing.assert_allclose(tl_corner, [49.5, 49.5], atol=0.2)


def test_overlapping_presets_refused_naming_both() -> None:
    specs = {n: boards.load_board(n) for n in ("even-larger-4x4", "coarse-3x3-arm2")}
    with pytest.raises(BoardError) as exc:
        boards.check_disjoint(specs)
    msg = str(exc.value)
    assert "even-larger-4x4" in msg and "coarse-3x3-arm2" in msg and "226..234" in msg and "9 ids" in msg
    assert exc.value.data["ids"] == list(range(226, 235))
    boards.check_disjoint({n: boards.load_board(n) for n in ("coarse-3x3-arm1", "coarse-3x3-arm2", "hand-4x2")})
    other_dict = specs["coarse-3x3-arm2"].model_copy(update={"dictionary": "DICT_5X5_250"})
    boards.check_disjoint({"a": specs["even-larger-4x4"], "b": other_dict})  # other dictionary: no collision


def test_load_board_by_path_spec_and_errors(tmp_path: Path) -> None:
    spec = boards.load_board("hand-4x2")
    p = tmp_path / "custom.json"
    p.write_text(boards.spec_json(spec))
    assert boards.load_board(p) == spec and boards.load_board(str(p)) == spec and boards.load_board(spec) is spec
    with pytest.raises(BoardError, match=r"unknown board 'nope'.*large-6x6"):
        boards.load_board("nope")
    with pytest.raises(InputFileError, match="file not found"):
        boards.load_board(tmp_path / "missing.json")
    p.write_text(json.dumps({**spec.model_dump(), "markers_y": "two"}))
    with pytest.raises(InputFileError, match=r"custom.json.*markers_y"):
        boards.load_board(p)


def _spec(**kw: object) -> BoardSpec:
    base: dict[str, object] = {
        "name": "t",
        "dictionary": "DICT_4X4_50",
        "markers_x": 2,
        "markers_y": 2,
        "marker_length_m": 0.02,
        "marker_separation_m": 0.002,
        "ids": [0, 1, 2, 3],
    }
    return BoardSpec.model_validate({**base, **kw})


def test_check_board_errors() -> None:
    boards.check_board(_spec())
    with pytest.raises(BoardError, match="needs 4 ids, got 3"):
        boards.check_board(_spec(ids=[0, 1, 2]))
    with pytest.raises(BoardError, match="distinct"):
        boards.check_board(_spec(ids=[0, 1, 1, 2]))
    with pytest.raises(BoardError, match=r"\[50, 51\] are outside DICT_4X4_50 \(0..49\)"):
        boards.check_board(_spec(ids=[0, 1, 50, 51]))
    with pytest.raises(BoardError, match=r"unknown ArUco dictionary 'DICT_9X9_1'.*DICT_6X6_250"):
        boards.check_board(_spec(dictionary="DICT_9X9_1"))
    with pytest.raises(BoardError, match=r"not a valid BoardSpec.*marker_length_m"):
        boards.board_from_dict({"dictionary": "DICT_4X4_50"}, "capture.json board")
    with pytest.raises(BoardError, match=r"not a valid BoardSpec.*grid board needs markers_x, markers_y"):
        boards.board_from_dict({"dictionary": "DICT_4X4_50", "marker_length_m": 0.02}, "capture.json board")


def test_cv_grid_board_matches_spec() -> None:
    spec = boards.load_board("large-6x6")
    grid = boards.cv_grid_board(spec)
    assert tuple(grid.getGridSize()) == (6, 6)
    assert grid.getMarkerLength() == pytest.approx(spec.marker_length_m)
    assert grid.getMarkerSeparation() == pytest.approx(spec.marker_separation_m)
    assert np.asarray(grid.getIds()).ravel().tolist() == spec.ids
