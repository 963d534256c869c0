"""Synthetic base-board image folders of the example bimanual station, and their truth."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from board_images import SIZE, K, board_pose, synthetic_image

from exocal import boards
from exocal.baseboard.station import load_station
from exocal.baseboard.tracker import PoolOptions, Tracker
from exocal.geometry import se3
from exocal.schema import CameraIntrinsics

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
STATION = EXAMPLES / "station_bimanual.json"
POS_TOL_MM = 3.0
ROT_TOL_DEG = 0.3

ARM1 = boards.load_board("coarse-3x3-arm1")
ARM2 = boards.load_board("coarse-3x3-arm2")
#: The default hand board: its ids 226..234 are arm2's (the two are never used together).
HAND = boards.load_board("even-larger-4x4")
T_ARM1_BOARD_IN_CAM = board_pose(-0.075)
T_ARM2_BOARD_IN_CAM = board_pose(0.075)
T_HAND_BOARD_IN_CAM = board_pose(0.09)
INTRINSICS = CameraIntrinsics(K=K.tolist(), dist=[0.0] * 5, image_size=SIZE)  # board_images' camera


def views(arms: tuple[str, ...] = ("arm1", "arm2")) -> list:
    """(board, T_board_in_cam) of the named arms (and "hand": the hand board :data:`HAND` where arm2's
    board would be), for :func:`board_images.synthetic_image`."""
    shown = [(ARM1, T_ARM1_BOARD_IN_CAM)] * ("arm1" in arms) + [(ARM2, T_ARM2_BOARD_IN_CAM)] * ("arm2" in arms)
    return shown + [(HAND, T_HAND_BOARD_IN_CAM)] * ("hand" in arms)


def station_tracker(
    history: int = 30, options: PoolOptions | None = None, intrinsics_where: str = "<intrinsics>"
) -> Tracker:
    """A Tracker of the example station's arms on :data:`INTRINSICS`."""
    arms = list(load_station(STATION).arms.values())
    return Tracker(arms, INTRINSICS, history, options or PoolOptions(), intrinsics_where)


def truth_cam_in_base(arm: str) -> np.ndarray:
    T_board_in_cam = T_ARM1_BOARD_IN_CAM if arm == "arm1" else T_ARM2_BOARD_IN_CAM
    return load_station(STATION).arm(arm).T_board_in_base @ se3.invert(T_board_in_cam)


def edited_station(tmp_path: Path, edit: Callable[[dict], object]) -> Path:
    """The example station with ``edit`` applied to its JSON, written to ``tmp_path/st.json``."""
    st = json.loads(STATION.read_text())
    edit(st)
    path = tmp_path / "st.json"
    path.write_text(json.dumps(st))
    return path


def make_folder(path: Path, n: int = 4, arms: tuple[str, ...] = ("arm1", "arm2"), seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    shown = views(arms)
    path.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        cv2.imwrite(str(path / f"{i:03d}.png"), synthetic_image(shown, rng))
    return path
