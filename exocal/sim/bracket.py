"""The dark bar that holds a hand-mounted board: from the hand to the back of the board's plate.

:func:`add_bracket` puts it into an ``MjSpec``; :func:`bracket_pose` gives the capsule's pose and half
length in the hand frame, the same numbers MuJoCo compiles its ``fromto`` into, so a compiled model's
bracket can follow a board placed elsewhere (:meth:`exocal.sim.scene.RobotScene.place_board`).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from exocal.geometry.se3 import Array
from exocal.sim.board_mount import BOARD_THICKNESS_M, PLATE_THICKNESS_M
from exocal.sim.panda_model import DARK

BRACKET_GEOM = "board_bracket"
BRACKET_RADIUS_M = 0.012
#: (3,) [m] where the bar leaves the hand, in the hand frame
BRACKET_START_M = np.array([0.0, 0.0, 0.03])


def bracket_ends(T_board_in_hand: Array) -> tuple[Array, Array]:
    """(3,), (3,) [m]: the bar's two ends in the hand frame; its cap stays behind the board's plate."""
    behind = -(BOARD_THICKNESS_M + PLATE_THICKNESS_M + BRACKET_RADIUS_M + 0.002)
    T = np.asarray(T_board_in_hand, dtype=np.float64)
    back = T[:3, :3] @ np.array([0.0, 0.0, behind]) + T[:3, 3]
    return BRACKET_START_M.copy(), back


def bracket_pose(T_board_in_hand: Array) -> tuple[Array, Array, float]:
    """The capsule in the hand frame: centre (3,) [m], quaternion wxyz (4,) turning z onto the bar, half
    length [m]. MuJoCo's ``fromto`` conversion: the shortest rotation from z onto the direction from the
    board's back to the hand (identity if it is along z)."""
    start, back = bracket_ends(T_board_in_hand)
    d = start - back
    half = 0.5 * float(np.linalg.norm(d))
    v = d / (2.0 * half)
    axis = np.cross([0.0, 0.0, 1.0], v)
    s = float(np.linalg.norm(axis))
    axis = np.array([1.0, 0.0, 0.0]) if s < 1e-10 else axis / s
    angle = np.arctan2(s, v[2])
    quat_wxyz = np.concatenate([[np.cos(angle / 2.0)], np.sin(angle / 2.0) * axis])
    return 0.5 * (start + back), quat_wxyz, half


def add_bracket(hand: Any, T_board_in_hand: Array) -> None:
    """Add the bar (a non-colliding capsule named :data:`BRACKET_GEOM`) to the ``hand`` body of a spec."""
    start, back = bracket_ends(T_board_in_hand)
    g = hand.add_geom()
    g.name = BRACKET_GEOM
    g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    g.fromto = np.concatenate([start, back])
    g.size = [BRACKET_RADIUS_M, 0.0, 0.0]
    g.rgba = DARK
    g.contype = 0
    g.conaffinity = 0
    g.mass = 0.05


def place_bracket(model: Any, geom_id: int, T_board_in_hand: Array) -> None:
    """Move the compiled bracket ``geom_id`` of ``model`` (an ``MjModel``) to hold a board at ``T_board_in_hand``."""
    pos, quat_wxyz, half = bracket_pose(T_board_in_hand)
    model.geom_pos[geom_id] = pos
    model.geom_quat[geom_id] = quat_wxyz
    model.geom_size[geom_id, 1] = half
    model.geom_rbound[geom_id] = BRACKET_RADIUS_M + half
    model.geom_aabb[geom_id, 3:] = [BRACKET_RADIUS_M, BRACKET_RADIUS_M, BRACKET_RADIUS_M + half]
