"""handeye: OpenCV's 7 closed-form solvers recover both transforms in both modes (pins their conventions)."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
import synth

from exocal.errors import SolveError
from exocal.geometry import se3
from exocal.handeye import closed_form as handeye
from exocal.vision import pnp

MODES = ("eye_to_hand", "eye_in_hand")
EXACT_POS_TOL_MM = 1e-3  # noise-free poses: every method is exact up to its numerics
EXACT_ROT_TOL_DEG = 1e-4
NOISY_POS_TOL_MM = 5.0  # closed form from 0.2 px PnP poses: a good initial guess, not the final answer
NOISY_ROT_TOL_DEG = 0.5


@pytest.fixture(scope="module", params=MODES)
def scene(request: pytest.FixtureRequest) -> synth.Scene:
    return synth.make_scene(np.random.default_rng(21), 12, request.param)


def _B(scene: synth.Scene) -> list[np.ndarray]:
    return [handeye.chain_motion(T, scene.mode) for T in scene.T_hand_in_world]


def test_chain_motion_and_model(scene: synth.Scene) -> None:
    # the module's chain: T_board_in_cam_i = inv(A) B_i C
    for B, T in zip(_B(scene), scene.T_board_in_cam, strict=True):
        np.testing.assert_allclose(se3.invert(scene.T_cam_in_mount) @ B @ scene.T_board_in_mount, T, atol=1e-12)


@pytest.mark.parametrize("method", handeye.ALL_METHODS)
def test_every_method_is_exact_on_noise_free_data(scene: synth.Scene, method: str) -> None:
    est = handeye.closed_form(method, _B(scene), scene.T_board_in_cam)
    assert est.method == method
    pos_A, rot_A = se3.pose_error(est.T_cam_in_mount, scene.T_cam_in_mount)
    pos_C, rot_C = se3.pose_error(est.T_board_in_mount, scene.T_board_in_mount)
    assert pos_A < EXACT_POS_TOL_MM and rot_A < EXACT_ROT_TOL_DEG, f"{method} {scene.mode} A: {pos_A} mm {rot_A} deg"
    assert pos_C < EXACT_POS_TOL_MM and rot_C < EXACT_ROT_TOL_DEG, f"{method} {scene.mode} C: {pos_C} mm {rot_C} deg"
    assert handeye.chain_consistency_mm(est, _B(scene), scene.T_board_in_cam) < EXACT_POS_TOL_MM


def test_all_seven_methods_listed() -> None:
    assert len(handeye.ALL_METHODS) == 7
    assert set(handeye.ALL_METHODS) == {"TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS", "SHAH", "LI"}


def test_best_closed_form_under_noise(scene: synth.Scene) -> None:
    rng = np.random.default_rng(5)
    obs = synth.observations(scene, rng, 0.2)
    T_pnp = [pnp.solve_pnp(o.object_points_m, o.image_points_px, scene.K, scene.dist).T_board_in_cam for o in obs]  # type: ignore[union-attr]
    B = _B(scene)
    best = handeye.best_closed_form(B, T_pnp)
    scores = {m: handeye.chain_consistency_mm(handeye.closed_form(m, B, T_pnp), B, T_pnp) for m in handeye.ALL_METHODS}
    assert handeye.chain_consistency_mm(best, B, T_pnp) == pytest.approx(min(scores.values()), abs=1e-12)
    pos, rot = se3.pose_error(best.T_cam_in_mount, scene.T_cam_in_mount)
    assert pos < NOISY_POS_TOL_MM and rot < NOISY_ROT_TOL_DEG, f"{best.method}: {pos:.2f} mm {rot:.3f} deg"


def test_board_from_camera_is_exact(scene: synth.Scene) -> None:
    C = handeye.board_from_camera(scene.T_cam_in_mount, _B(scene), scene.T_board_in_cam)
    np.testing.assert_allclose(C, scene.T_board_in_mount, atol=1e-10)


def test_too_few_poses_and_unknown_method(scene: synth.Scene) -> None:
    B, T = _B(scene)[:2], scene.T_board_in_cam[:2]
    with pytest.raises(SolveError, match=">= 3 poses, got 2"):
        handeye.closed_form("TSAI", B, T)
    with pytest.raises(SolveError, match=">= 3 poses, got 2"):
        handeye.best_closed_form(B, T)
    with pytest.raises(SolveError) as exc:
        handeye.closed_form("FOO", _B(scene), scene.T_board_in_cam)
    assert "unknown closed-form method 'FOO'" in str(exc.value)
    assert all(m in str(exc.value) for m in handeye.ALL_METHODS)


def test_a_failing_method_does_not_log_to_stderr(capfd: pytest.CaptureFixture[str]) -> None:
    """Pure translations: OpenCV's Tsai gives up and logs "Hand-eye calibration failed!" from C++ (fd 2),
    which a user saw above exocal's own message; the log is silenced around the call (and restored)."""
    import cv2

    B = [se3.make_T(np.eye(3), [0.1 * i, 0.0, 0.0]) for i in range(5)]
    T = [se3.make_T(np.eye(3), [0.0, 0.0, 1.0 + 0.1 * i]) for i in range(5)]
    level = cv2.utils.logging.getLogLevel()
    with contextlib.suppress(SolveError):  # Tsai returns a (meaningless) estimate or refuses: either is fine here
        handeye.closed_form("TSAI", B, T)
    assert "Hand-eye calibration failed" not in capfd.readouterr().err
    assert cv2.utils.logging.getLogLevel() == level
