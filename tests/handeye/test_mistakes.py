"""mistakes.check_camera_moved: a camera knocked mid-capture is named at its split; its shortcuts keep the
verdict of the full search over every split."""

from __future__ import annotations

import numpy as np
import pytest
import synth

from exocal.geometry import se3
from exocal.handeye import closed_form as handeye
from exocal.handeye.mistakes import CAMERA_MOVED_FACTOR, CAMERA_MOVED_FLOOR_MM, CameraMovedError, check_camera_moved


def _pnp_poses(n: int, seed: int, split: int | None, noise_mm: float = 0.3) -> tuple[dict, dict, list[int]]:
    """B and board-in-camera poses (with PnP-like noise) of a scene whose camera moves after ``split``."""
    rng = np.random.default_rng(seed)
    s = synth.make_scene(rng, n)
    bump = se3.make_T(se3.rpy_to_R([0.0, 0.03, 0.02]), [0.03, 0.0, 0.01])  # knocked 3 cm, ~2 deg
    B, T = {}, {}
    for k in range(n):
        A = s.T_cam_in_mount @ bump if split is not None and k >= split else s.T_cam_in_mount
        noise = se3.make_T(se3.rotvec_to_R(rng.normal(0, 2e-4, 3)), rng.normal(0, noise_mm * 1e-3, 3))
        B[k] = handeye.chain_motion(s.T_hand_in_world[k], s.mode)
        T[k] = se3.invert(A) @ B[k] @ s.T_board_in_mount @ noise
    return B, T, list(range(n))


def _full_search(candidates: list[int], B: dict, T: dict) -> int | None:
    """The check without shortcuts: every split's two groups scored; the split_after it names, or None."""

    def score(idx: list[int]) -> float:
        Bs, Ts = [B[i] for i in idx], [T[i] for i in idx]
        return handeye.chain_consistency_mm(handeye.best_closed_form(Bs, Ts), Bs, Ts)

    n = len(candidates)
    whole = score(candidates)
    best = min((max(score(candidates[:k]), score(candidates[k:])), k) for k in range(3, n - 2))
    if whole > CAMERA_MOVED_FACTOR * max(best[0], CAMERA_MOVED_FLOOR_MM):
        return candidates[best[1] - 1]
    return None


@pytest.mark.parametrize("split", [4, 9, 13])
def test_a_camera_moved_mid_capture_is_named_at_its_split(split: int) -> None:
    B, T, cand = _pnp_poses(17, split, split)
    with pytest.raises(CameraMovedError, match=f"moved between frame {split - 1} and frame {split}") as exc:
        check_camera_moved(cand, B, T)
    assert exc.value.data["split_after"] == split - 1 == _full_search(cand, B, T)


def test_a_camera_that_stayed_passes() -> None:
    B, T, cand = _pnp_poses(16, 3, None)
    check_camera_moved(cand, B, T)
    assert _full_search(cand, B, T) is None


def test_the_shortcuts_give_the_full_searchs_verdict() -> None:
    """Noisy poses near the threshold too (large PnP noise, a few mis-paired frames): same verdict and split."""
    for seed, split, noise_mm in [(11, None, 3.0), (12, 8, 3.0), (13, None, 0.3), (14, 6, 8.0), (15, None, 8.0)]:
        B, T, cand = _pnp_poses(14, seed, split, noise_mm)
        if seed == 13:  # three images paired with the wrong robot pose: bad frames, not a moved camera
            T[3], T[8], T[11] = T[9], T[2], T[5]
        want = _full_search(cand, B, T)
        try:
            check_camera_moved(cand, B, T)
            got = None
        except CameraMovedError as exc:
            got = exc.data["split_after"]
        assert got == want, (seed, got, want)


def test_too_few_frames_to_split_are_not_checked() -> None:
    B, T, cand = _pnp_poses(5, 4, 3)  # the camera moved after pose 3
    try:
        check_camera_moved(cand, B, T)  # 5 < 2 x 3 poses: no split has two groups that can be solved
    except CameraMovedError as exc:
        pytest.fail(f"a split of 5 poses was judged: {exc}")
    B, T, cand = _pnp_poses(12, 4, 6)  # the same move, with poses enough on both sides: found
    with pytest.raises(CameraMovedError):
        check_camera_moved(cand, B, T)
