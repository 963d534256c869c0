"""The board bracket: its compiled pose is the one bracket_pose computes, and place_bracket moves it there."""

from __future__ import annotations

import mujoco
import numpy as np

from exocal.geometry import se3
from exocal.sim.bracket import BRACKET_GEOM, BRACKET_RADIUS_M, add_bracket, bracket_ends, bracket_pose, place_bracket
from exocal.sim.scene import DEFAULT_T_BOARD_IN_HAND

ALONG_Z = se3.make_T(np.eye(3), [0.0, 0.0, 0.2])  # a board straight ahead along the hand z: the bar along z


def _compiled(T_board_in_hand: np.ndarray) -> tuple[mujoco.MjModel, int]:
    spec = mujoco.MjSpec()
    hand = spec.worldbody.add_body()
    hand.name = "hand"
    add_bracket(hand, T_board_in_hand)
    model = spec.compile()
    return model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, BRACKET_GEOM)


def _bracket_arrays(model: mujoco.MjModel, g: int) -> list[np.ndarray]:
    return [np.array(a[g]) for a in (model.geom_pos, model.geom_quat, model.geom_size, model.geom_rbound)]


def test_bracket_pose_is_what_mujoco_compiles_from_the_ends():
    rng = np.random.default_rng(3)
    poses = [DEFAULT_T_BOARD_IN_HAND, ALONG_Z]
    for _ in range(5):
        poses.append(se3.make_T(se3.rpy_to_R(rng.uniform(-3, 3, 3)), rng.uniform(-0.1, 0.1, 3) + np.array([0, 0, 0.1])))
    for T in poses:
        model, g = _compiled(T)
        pos, quat_wxyz, half = bracket_pose(T)
        start, back = bracket_ends(T)
        np.testing.assert_allclose(model.geom_pos[g], pos, atol=1e-12)
        np.testing.assert_allclose(model.geom_quat[g], quat_wxyz, atol=1e-12)
        np.testing.assert_allclose(model.geom_size[g][:2], [BRACKET_RADIUS_M, half], atol=1e-12)
        assert abs(2 * half - np.linalg.norm(back - start)) < 1e-12
        np.testing.assert_allclose(pos - se3.quat_wxyz_to_R(quat_wxyz)[:, 2] * half, back, atol=1e-12)  # z: to the hand


def test_place_bracket_moves_a_compiled_bracket_to_a_new_board():
    old, new = DEFAULT_T_BOARD_IN_HAND, se3.make_T(se3.rpy_to_R([0.4, -0.2, 1.1]), [0.05, -0.03, 0.12])
    model, g = _compiled(old)
    want_model, want_g = _compiled(new)
    place_bracket(model, g, new)
    for got, want in zip(_bracket_arrays(model, g), _bracket_arrays(want_model, want_g), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(model.geom_aabb[g], want_model.geom_aabb[want_g], atol=1e-12)
    place_bracket(model, g, old)
    back_model, back_g = _compiled(old)
    for got, want in zip(_bracket_arrays(model, g), _bracket_arrays(back_model, back_g), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)
