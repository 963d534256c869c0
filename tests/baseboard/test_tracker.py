"""The per-frame pooling loop on synthetic two-board frames: options, size check, best frame, solve."""

from __future__ import annotations

import numpy as np
import pytest
from board_images import K, synthetic_image
from station_scenes import POS_TOL_MM, ROT_TOL_DEG, station_tracker, truth_cam_in_base, views

from exocal.baseboard.tracker import PoolOptions, Tracker, check_image_size
from exocal.errors import ExocalError, InputFileError, SolveError
from exocal.geometry import se3
from exocal.schema import CameraIntrinsics


def tracker(options: PoolOptions | None = None, history: int = 30) -> Tracker:
    return station_tracker(history, options, "intr.json")


def test_pool_options_name_the_parameter_and_choices() -> None:
    with pytest.raises(ExocalError, match=r"`pooling` 'magic': expected one of photometric, mean_image, corner_union"):
        PoolOptions(pooling="magic")
    with pytest.raises(ExocalError, match=r"`corner_refine` 'x': expected one of edge, subpix"):
        PoolOptions(corner_refine="x")
    assert PoolOptions().keeps_patches and not PoolOptions().falls_back_to_corner_union
    assert PoolOptions("subpix", "mean_image").falls_back_to_corner_union
    assert not PoolOptions("subpix", "corner_union").falls_back_to_corner_union
    assert not PoolOptions("edge", "corner_union").keeps_patches


def test_check_image_size_names_both_sizes() -> None:
    intr = CameraIntrinsics(K=K.tolist(), image_size=(1280, 720))
    with pytest.raises(InputFileError, match="intrinsics are for 1280x720 images but frame 'f0' is 800x600"):
        check_image_size(np.zeros((600, 800, 3), np.uint8), intr, "f0", "intr.json")
    check_image_size(np.zeros((720, 1280, 3), np.uint8), intr, "f0", "intr.json")


def test_tracker_pools_both_arms_and_keeps_the_best_frame() -> None:
    rng = np.random.default_rng(0)
    tr = tracker(PoolOptions(pooling="mean_image"))
    images = [synthetic_image(views(), rng) for _ in range(3)]
    ests = [tr.add(f"f{i}", img) for i, img in enumerate(images)]
    assert tr.n_frames == 3 and all(set(e) == {"arm1", "arm2"} for e in ests)
    for name in ("arm1", "arm2"):
        pooler = tr.poolers[name]
        assert pooler.n_seen == 3 and pooler.n_detected == 3
        assert all(f.patch is not None for f in pooler.history.frames)  # edge corners + mean image: patches kept
        rms, image, est = tr.best[name]
        per_frame = [e[name] for e in ests]
        assert rms == min(e.rms_px for e in per_frame if e is not None)
        assert image is images[[e.label for e in per_frame if e is not None].index(est.label)]
        res = tr.solve(name, 3)
        pos, rot = se3.pose_error(res.T_cam_in_base, truth_cam_in_base(name))
        assert res.pooled.method == "mean_image" and pos < POS_TOL_MM and rot < ROT_TOL_DEG


def test_tracker_refuses_a_wrong_size_and_names_an_unseen_board() -> None:
    rng = np.random.default_rng(1)
    tr = tracker(PoolOptions(pooling="corner_union"))
    with pytest.raises(InputFileError, match=r"intr.json: intrinsics are for 800x600 images but frame .big. is"):
        tr.add("big", np.zeros((700, 900, 3), np.uint8))
    assert tr.n_frames == 0
    est = tr.add("only-arm1", synthetic_image(views(("arm1",)), rng))
    assert est["arm1"] is not None and est["arm2"] is None
    assert tr.poolers["arm1"].history.frames[0].patch is None  # corner_union keeps no patches
    with pytest.raises(SolveError, match=r"board 'coarse-3x3-arm2' of arm 'arm2' \(ids 226..234\).* 1 frames read"):
        tr.solve("arm2", 10)
    with pytest.raises(ExocalError, match="unknown arm 'arm9': this tracker pools arm1, arm2"):
        tr.solve("arm9", 10)


def test_hand_board_sharing_arm2_ids_is_not_arm2() -> None:
    """The hand board even-larger-4x4 carries arm2's ids 226..234 in another layout: arm2 stays unseen."""
    rng = np.random.default_rng(3)
    tr = tracker(PoolOptions(pooling="corner_union"))
    for i in range(2):
        est = tr.add(f"f{i}", synthetic_image(views(("arm1", "hand")), rng))
        assert est["arm1"] is not None and est["arm2"] is None
    arm2 = tr.poolers["arm2"]
    assert (arm2.n_seen, arm2.n_detected, arm2.n_off_layout, len(arm2.history)) == (2, 0, 2, 0)
    assert tr.poolers["arm1"].n_off_layout == 0
    with pytest.raises(SolveError, match=r"arm .arm2. .*2 frames read; 2 of them show markers with its ids that"):
        tr.solve("arm2", 10)
    pos, rot = se3.pose_error(tr.solve("arm1", 2).T_cam_in_base, truth_cam_in_base("arm1"))
    assert pos < POS_TOL_MM and rot < ROT_TOL_DEG
