"""Mean-image and photometric pooling on homography-rendered noisy frames of a static board with known truth."""

from __future__ import annotations

import numpy as np
import pytest
from synth import K_TRUE, board_image_in_camera

from exocal import boards
from exocal.baseboard import photometric
from exocal.baseboard import pooled as pool
from exocal.baseboard.mean_image import PATCH_MARGIN_PX, crop_patch, mean_image_corners
from exocal.baseboard.pooled import FrameEstimate, estimate_frame, pooled_solve
from exocal.geometry import se3
from exocal.vision.detect import detect_boards, to_gray

SPEC = boards.load_board("coarse-3x3-arm1")
DIST = np.zeros(5)
#: The base-board geometry of the YAM sim: ~30 px markers, ~1.2 m, tilted ~30 deg.
T_BOARD_IN_CAM = se3.make_T(se3.rpy_to_R([np.pi - 0.55, 0.05, 0.2]), [0.05, -0.02, 1.2])
#: Printed black reflects a few percent: the render's black sits at this level [DN], not at 0.
BLACK_DN = 20.0
NOISE_DN = 12.0
N_FRAMES = 10
#: Mean-image pooling must beat the union of the frames' corners by at least this factor here
#: (measured 0.161 vs 0.200 mm at seed 0 with the +-1.5 px gradient band, 0.199 vs 0.279 mm with the
#: +-2 px one: the corner union keeps the noise-induced corner bias, which the narrower band shrank).
MIN_GAIN = 1.2
#: Photometric pooling's camera error under a 0.6 px lens blur, at most this fraction of the mean image's
#: (measured 0.119 vs 0.350 mm with the +-1.5 px gradient band, 0.119 vs 0.549 mm with the +-2 px one).
PHOTOMETRIC_GAIN = 0.4


def clean_image(T_board_in_cam: np.ndarray = T_BOARD_IN_CAM, lens_blur_px: float = 0.0) -> np.ndarray:
    img = board_image_in_camera(SPEC, T_board_in_cam, K_TRUE, lens_blur_px=lens_blur_px).astype(np.float32)
    return BLACK_DN + img * (1.0 - BLACK_DN / 255.0)


def noisy_frames(rng: np.random.Generator, clean: np.ndarray, n: int, first: int = 0) -> list[FrameEstimate]:
    out = []
    for i in range(n):
        img = np.clip(np.rint(clean + rng.normal(0.0, NOISE_DN, clean.shape)), 0, 255).astype(np.uint8)
        obs = detect_boards(img, {"b": SPEC})["b"]
        est = estimate_frame(f"f{first + i}", obs, K_TRUE, DIST, gray=to_gray(img))
        assert est is not None and est.patch is not None
        out.append(est)
    return out


def pos_err_mm(T: np.ndarray) -> float:
    return float(np.linalg.norm(T[:3, 3] - T_BOARD_IN_CAM[:3, 3]) * 1000.0)


def cam_err_mm(T_board_in_cam: np.ndarray) -> float:
    """Error of the camera's position in the board frame (what pool-pnp reports) [mm]."""
    return se3.pose_error(se3.invert(T_board_in_cam), se3.invert(T_BOARD_IN_CAM))[0]


@pytest.fixture(scope="module")
def frames() -> list[FrameEstimate]:
    return noisy_frames(np.random.default_rng(0), clean_image(), N_FRAMES)


def test_crop_patch_keeps_a_margin_and_stays_inside_the_image() -> None:
    gray = np.arange(100 * 80, dtype=np.uint8).reshape(80, 100)
    p = crop_patch(gray, np.array([[20.2, 30.7], [40.0, 35.0]]), SPEC)
    assert p.origin_px == (20 - PATCH_MARGIN_PX, 30 - PATCH_MARGIN_PX)
    assert np.array_equal(p.gray, gray[30 - PATCH_MARGIN_PX : 36 + PATCH_MARGIN_PX, 8 : 41 + PATCH_MARGIN_PX])
    assert p.cells == 8 and p.gap_fraction == pytest.approx(0.1)
    edge = crop_patch(gray, np.array([[2.0, 3.0], [99.0, 79.0]]), SPEC)
    assert edge.origin_px == (0, 0) and edge.gray.shape == (80, 100)


@pytest.mark.slow
def test_mean_image_beats_the_corner_union_on_noisy_frames(frames: list[FrameEstimate]) -> None:
    mean = pooled_solve(frames, K_TRUE, DIST, "mean_image")
    union = pooled_solve(frames, K_TRUE, DIST, "corner_union")
    assert mean.method == "mean_image" and union.method == "corner_union"
    assert mean.n_frames == N_FRAMES and mean.labels == [f.label for f in frames]
    assert mean.n_points == 36 and union.n_points == 36 * N_FRAMES
    assert pos_err_mm(mean.T_board_in_cam) * MIN_GAIN < pos_err_mm(union.T_board_in_cam)
    singles = sorted(pos_err_mm(f.T_board_in_cam) for f in frames)
    assert pos_err_mm(mean.T_board_in_cam) < singles[len(singles) // 2]


@pytest.mark.slow
def test_frames_that_moved_are_left_out_of_the_mean(frames: list[FrameEstimate]) -> None:
    # the board moved by 3 mm sideways (~3.5 px) in two more frames: they must not blur the mean
    moved = T_BOARD_IN_CAM @ se3.make_T(np.eye(3), [0.003, 0.0, 0.0])
    extra = noisy_frames(np.random.default_rng(1), clean_image(moved), 2, first=N_FRAMES)
    res = mean_image_corners(
        [f.label for f in frames + extra],
        [f.corner_keys for f in frames + extra],
        [f.image_points_px for f in frames + extra],
        [f.patch for f in frames + extra if f.patch is not None],
    )
    assert res is not None
    assert res.labels == [f.label for f in frames] and res.n_frames == N_FRAMES


@pytest.mark.slow
def test_no_mean_without_two_agreeing_frames_or_patches(frames: list[FrameEstimate]) -> None:
    one = frames[:1]
    assert mean_image_corners(["a"], [one[0].corner_keys], [one[0].image_points_px], [one[0].patch]) is None
    no_patch = [
        FrameEstimate(f.label, f.corner_keys, f.object_points_m, f.image_points_px, f.pnp, f.marker_px) for f in frames
    ]
    for pooling in ("photometric", "mean_image"):
        assert pooled_solve(no_patch, K_TRUE, DIST, pooling).method == "corner_union"
        assert pooled_solve(frames[:1], K_TRUE, DIST, pooling).method == "corner_union"


@pytest.fixture(scope="module")
def blurred_frames() -> list[FrameEstimate]:
    # a 0.6 px lens blur lets neighbouring edges into the corner fits: a bias every frame shares
    return noisy_frames(np.random.default_rng(2), clean_image(lens_blur_px=0.6), 6)


@pytest.mark.slow
def test_photometric_pooling_removes_the_blur_bias_of_edge_corners(blurred_frames: list[FrameEstimate]) -> None:
    photo = pooled_solve(blurred_frames, K_TRUE, DIST, "photometric")
    mean = pooled_solve(blurred_frames, K_TRUE, DIST, "mean_image")
    assert photo.method == "photometric" and photo.photometric is not None and photo.noise_model == "pixels"
    assert photo.photometric.blur_px == pytest.approx(0.6, abs=0.1)
    assert photo.static_corner_px == pool.STATIC_CORNER_PX["photometric"]
    assert cam_err_mm(photo.T_board_in_cam) < PHOTOMETRIC_GAIN * cam_err_mm(mean.T_board_in_cam)


@pytest.mark.slow
def test_photometric_pose_that_strays_or_does_not_converge_is_not_used(
    blurred_frames: list[FrameEstimate], monkeypatch: pytest.MonkeyPatch
) -> None:
    with monkeypatch.context() as m:
        m.setattr(pool, "MAX_PHOTOMETRIC_SHIFT_PX", 0.0)
        res = pooled_solve(blurred_frames, K_TRUE, DIST, "photometric")
        assert res.method == "mean_image" and res.photometric is None
    with monkeypatch.context() as m:
        m.setattr(photometric, "MAX_ITERATIONS", 0)
        res = pooled_solve(blurred_frames, K_TRUE, DIST, "photometric")
        assert res.method == "mean_image" and res.photometric is None
        assert res.static_corner_px == pool.STATIC_CORNER_PX["mean_image"] and res.noise_model == "corners"


@pytest.mark.slow
def test_sharp_images_keep_the_mean_image_corners(frames: list[FrameEstimate]) -> None:
    # no lens blur: edge corners are unbiased; the photometric fit only confirms the image is sharp
    res = pooled_solve(frames, K_TRUE, DIST, "photometric")
    assert res.method == "mean_image" and res.photometric is not None
    assert res.photometric.blur_px < pool.PHOTOMETRIC_MIN_BLUR_PX
    same = pooled_solve(frames, K_TRUE, DIST, "mean_image")
    np.testing.assert_allclose(res.T_board_in_cam, same.T_board_in_cam, atol=1e-12)
