"""detect: synthetic boards warped by a known homography; subpixel corners, splitting by id, diagnostics."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from exocal import boards
from exocal.errors import BoardError, ExocalError
from exocal.schema import BoardSpec
from exocal.vision import detect

PX_PER_M = 25_000.0  # hand-4x2 (40 mm / 4 mm) and the test board below land on whole pixels at this scale
SUPERSAMPLE = 4  # warp at 4x (a downscale of the source), then box-filter down: an area-coverage render
CANVAS = (1280, 960)  # (width, height) [px]
PAD = 200  # white source pixels around the board image before warping
ALIGNED_TOL_PX = 0.1  # sharp, pixel-aligned board: every corner vs the exact truth
# Anti-aliased perspective warps, corners vs the homography-mapped truth. The target is 0.1 px; measured with
# the default edge-fit refinement (exocal.corners): mean 0.04-0.08 px, worst corner 0.14-0.18 px.
MEAN_TOL_PX = 0.1
MAX_TOL_PX = 0.25


def _truth_source_corners(spec: BoardSpec, px_per_m: float = PX_PER_M) -> dict[int, np.ndarray]:
    """Marker corners in the board image [px, pixel-centre convention]: edge of pixel 0 is -0.5."""
    w, h = boards.extent_m(spec)
    out = {}
    for marker_id, c in boards.geometry(spec).corners_by_id.items():
        u = (c[:, 0] + w / 2) * px_per_m - 0.5
        v = (h / 2 - c[:, 1]) * px_per_m - 0.5
        out[marker_id] = np.stack([u, v], axis=1)
    return out


def _render(placements: list[tuple[BoardSpec, np.ndarray]]) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """Warp each board image onto a white canvas; (gray canvas, id -> (4, 2) true corners [px])."""
    s = SUPERSAMPLE
    hi = np.full((CANVAS[1] * s, CANVAS[0] * s), 255, np.uint8)
    # low-res pixel centre c relates to high-res pixel centre h by c = (h + 0.5) / s - 0.5
    down = np.array([[1 / s, 0, 0.5 / s - 0.5], [0, 1 / s, 0.5 / s - 0.5], [0, 0, 1]])
    truth: dict[int, np.ndarray] = {}
    for spec, dst_quad in placements:
        img = boards.board_image(spec, PX_PER_M)
        h, w = img.shape
        src_quad = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]], np.float32)
        H_lo = cv2.getPerspectiveTransform(src_quad, dst_quad.astype(np.float32)).astype(np.float64)
        # warp a white-padded copy: bilinear sampling at the image border would shift the outer marker edges
        padded = cv2.copyMakeBorder(img, PAD, PAD, PAD, PAD, cv2.BORDER_CONSTANT, value=255)
        shift = np.array([[1.0, 0, -PAD], [0, 1, -PAD], [0, 0, 1]])  # padded -> unpadded pixel coordinates
        H_hi = np.linalg.inv(down) @ H_lo @ shift
        warped = cv2.warpPerspective(padded, H_hi, hi.shape[::-1], flags=cv2.INTER_LINEAR, borderValue=255)
        mask = cv2.warpPerspective(np.full_like(padded, 255), H_hi, hi.shape[::-1], flags=cv2.INTER_NEAREST)
        hi = np.where(mask > 0, warped, hi)
        for marker_id, uv in _truth_source_corners(spec).items():
            p = np.c_[uv, np.ones(4)] @ H_lo.T
            truth[marker_id] = p[:, :2] / p[:, 2:]
    canvas = cv2.resize(hi, CANVAS, interpolation=cv2.INTER_AREA)
    return canvas, truth


HAND_QUAD = np.array([[180.0, 220.0], [1010.0, 160.0], [1060.0, 640.0], [150.0, 600.0]])  # perspective, tilted


def test_pixel_aligned_corners_exact() -> None:
    spec = boards.load_board("hand-4x2")
    img = boards.board_image(spec, 2500.0)  # 100 px markers, 10 px gaps, every edge on a pixel boundary
    canvas = np.full((img.shape[0] + 80, img.shape[1] + 80), 255, np.uint8)
    canvas[40:-40, 40:-40] = img
    det = detect.detect_markers(canvas, spec.dictionary)
    assert sorted(det.ids.tolist()) == spec.ids
    for marker_id, uv in _truth_source_corners(spec, 2500.0).items():
        found = det.corners_px[det.ids == marker_id][0]
        assert np.abs(found - (uv + 40.0)).max() < ALIGNED_TOL_PX


def test_subpixel_corners_match_homography_truth() -> None:
    spec = boards.load_board("hand-4x2")
    assert boards.board_image(spec, PX_PER_M).shape == (2100, 4300)  # whole-pixel layout, as the truth assumes
    image, truth = _render([(spec, HAND_QUAD)])
    det = detect.detect_markers(image, spec.dictionary)
    assert sorted(det.ids.tolist()) == spec.ids
    err = np.array([np.linalg.norm(det.corners_px[k] - truth[int(i)], axis=1) for k, i in enumerate(det.ids)])
    assert err.mean() < MEAN_TOL_PX and err.max() < MAX_TOL_PX, (
        f"corner error mean {err.mean():.3f} max {err.max():.3f}"
    )
    assert det.image_size == CANVAS and det.median_marker_px is not None and det.median_marker_px > 100

    obs, det2 = detect.detect_board(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR), spec)  # colour input too
    assert obs.n_corners == 4 * len(spec.ids) and np.array_equal(det2.ids, det.ids)
    geo = boards.geometry(spec)
    np.testing.assert_allclose(obs.object_points_m, geo.object_points(obs.ids))
    # each image point sits with its own object point: re-project through the fitted homography
    H, _ = cv2.findHomography(obs.object_points_m[:, :2], obs.image_points_px)
    p = np.c_[obs.object_points_m[:, :2], np.ones(obs.n_corners)] @ H.T
    assert np.abs(p[:, :2] / p[:, 2:] - obs.image_points_px).max() < MAX_TOL_PX


def _small_board() -> BoardSpec:
    return BoardSpec(
        name="small-3x3",
        dictionary="DICT_6X6_250",
        markers_x=3,
        markers_y=3,
        marker_length_m=0.02,
        marker_separation_m=0.004,
        ids=list(range(217, 226)),
    )


def test_detect_boards_splits_two_disjoint_boards_by_id() -> None:
    hand = boards.load_board("hand-4x2")
    small = _small_board()
    left_quad = np.array([[60.0, 120.0], [650.0, 90.0], [670.0, 420.0], [50.0, 400.0]])
    right_quad = np.array([[780.0, 500.0], [1200.0, 520.0], [1180.0, 900.0], [800.0, 880.0]])
    image, truth = _render([(hand, left_quad), (small, right_quad)])
    obs = detect.detect_boards(image, {"hand": hand, "small": small})
    assert set(obs) == {"hand", "small"}
    assert sorted(obs["hand"].ids.tolist()) == hand.ids
    assert sorted(obs["small"].ids.tolist()) == small.ids
    for name, spec in (("hand", hand), ("small", small)):
        o = obs[name]
        np.testing.assert_allclose(o.object_points_m, boards.geometry(spec).object_points(o.ids))
        err = np.linalg.norm(o.image_points_px - np.concatenate([truth[int(i)] for i in o.ids]), axis=1)
        assert err.mean() < MEAN_TOL_PX and err.max() < MAX_TOL_PX, f"{name}: mean {err.mean():.3f} max {err.max():.3f}"
    with pytest.raises(BoardError, match="share marker ids"):
        detect.detect_boards(image, {"a": small, "b": small.model_copy(update={"name": "copy"})})


def test_observe_other_dictionary_is_empty_and_describe_miss() -> None:
    hand = boards.load_board("hand-4x2")
    image, _ = _render([(hand, HAND_QUAD)])
    det = detect.detect_markers(image, hand.dictionary)
    other = hand.model_copy(update={"dictionary": "DICT_5X5_250", "name": "five"})
    assert detect.observe(det, other).n_corners == 0
    missing = detect.observe(det, _small_board())
    assert missing.n_corners == 0 and missing.marker_px is None

    msg = detect.describe_miss(det, _small_board())
    assert "small-3x3" in msg and "DICT_6X6_250" in msg and "217..225" in msg and "1280x960" in msg
    assert f"found {len(hand.ids)} markers of other ids [242" in msg

    blank = np.full((480, 640), 255, np.uint8)
    empty = detect.detect_markers(blank, hand.dictionary)
    assert len(empty.ids) == 0 and empty.corners_px.shape == (0, 4, 2) and empty.median_marker_px is None
    msg = detect.describe_miss(empty, hand)
    assert "640x480" in msg and "hand-4x2" in msg and "wrong dictionary" in msg and "other ids" not in msg


def test_median_marker_px() -> None:
    square = np.array([[[0, 0], [10, 0], [10, 10], [0, 10]], [[0, 0], [30, 0], [30, 30], [0, 30]]], float)
    assert detect.median_marker_px(square) == 20.0
    assert detect.median_marker_px(np.zeros((0, 4, 2))) is None


def test_edge_refinement_beats_cornersubpix() -> None:
    """The default edge fits remove most of cornerSubPix's pull into the marker (0.15 px mean here)."""
    spec = boards.load_board("hand-4x2")
    image, truth = _render([(spec, HAND_QUAD)])
    mean_err = {}
    for mode in ("edge", "subpix"):
        det = detect.detect_markers(image, spec.dictionary, corner_refine=mode)
        err = [np.linalg.norm(det.corners_px[k] - truth[int(i)], axis=1) for k, i in enumerate(det.ids)]
        mean_err[mode] = float(np.mean(err))
    assert mean_err["edge"] < 0.5 * mean_err["subpix"], mean_err
    with pytest.raises(ExocalError, match=r"corner refinement .magic.: expected one of edge, subpix"):
        detect.detect_markers(image, spec.dictionary, corner_refine="magic")
