"""Predict how well a pose list will calibrate, before driving the robot.

Projects the board through the (simulated or assumed) setup for every pose,
keeps the poses where the whole board is in view and faces the camera, and
evaluates the covariance of the joint solve at the truth for a given corner
noise. No rendering and no optimisation: a pose list can be checked in
milliseconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exocal import boards
from exocal.estimation.uncertainty import Sigma, sigma_from_cov
from exocal.geometry import se3
from exocal.geometry.projection import intrinsics_vector
from exocal.geometry.se3 import Array
from exocal.handeye import closed_form as handeye
from exocal.handeye import diagnostics
from exocal.handeye.chain import ChainData, ChainModel, Unknowns
from exocal.schema import BoardSpec

#: Corner noise assumed for the prediction [px] (edge-refined corners at 1080p measured ~0.1-0.2 px).
DEFAULT_CORNER_NOISE_PX = 0.2
GOOD_POS_MM = 0.5
GOOD_ROT_DEG = 0.05


@dataclass(frozen=True)
class PosePlan:
    visible: list[int]  # pose indices whose whole board is in view
    hidden: dict[int, str]  # pose index -> why it will not be usable
    sigma_camera: Sigma | None  # predicted 1-sigma of the camera pose (None: too few poses)
    sigma_board: Sigma | None
    motion: diagnostics.MotionReport | None

    def verdict(self) -> tuple[bool, list[str]]:
        """(good enough, messages naming what is missing)."""
        msgs: list[str] = []
        if self.sigma_camera is None:
            return False, [f"only {len(self.visible)} poses show the whole board: need >= 3 (aim for 15+)"]
        if self.motion is not None:
            msgs.extend(self.motion.warnings())
        s = self.sigma_camera
        ok = s.pos_mm <= GOOD_POS_MM and s.rot_deg <= GOOD_ROT_DEG and not msgs
        if not ok and self.motion is not None and not msgs:
            msgs.append(
                f"predicted camera 1-sigma {s.pos_mm:.2f} mm / {s.rot_deg:.3f} deg exceeds {GOOD_POS_MM} mm / "
                f"{GOOD_ROT_DEG} deg: add poses rotating the hand about "
                f"{diagnostics.axis_name(self.motion.weakest_axis_world)}"
            )
        return ok, msgs


def plan(
    T_hand_in_world: Sequence[Array],
    T_cam_in_mount: Array,
    T_board_in_mount: Array,
    K: Array,
    image_size: tuple[int, int],
    board: BoardSpec,
    mode: str = "eye_to_hand",
    corner_noise_px: float = DEFAULT_CORNER_NOISE_PX,
    margin_px: float = 5.0,
) -> PosePlan:
    """Predicted uncertainty of a calibration from these robot poses.

    ``T_cam_in_mount`` / ``T_board_in_mount``: camera and board in their mounts (see ``SolveOutcome``).
    """
    X = boards.geometry(board).points
    intr = intrinsics_vector(K, np.zeros(5))
    visible, hidden, Bs = [], {}, []
    w, h = image_size
    for i, Th in enumerate(T_hand_in_world):
        B = handeye.chain_motion(np.asarray(Th), mode)
        T = se3.invert(T_cam_in_mount) @ B @ T_board_in_mount
        P = se3.transform_points(T, X)
        if np.any(P[:, 2] <= 0.05):
            hidden[i] = "board behind or too close to the camera"
            continue
        if T[2, 2] > -0.17:  # board normal within ~80 deg of the viewing direction
            hidden[i] = "board seen edge-on or from behind"
            continue
        uv = P[:, :2] / P[:, 2:3] * intr[:2] + intr[2:4]
        if np.any(uv < margin_px) or np.any(uv[:, 0] > w - margin_px) or np.any(uv[:, 1] > h - margin_px):
            hidden[i] = "board (partly) outside the image"
            continue
        visible.append(i)
        Bs.append(B)
    if len(visible) < 3:
        return PosePlan(visible, hidden, None, None, None)
    data = ChainData(
        np.tile(X, (len(Bs), 1)), np.zeros((len(X) * len(Bs), 2)), np.repeat(np.arange(len(Bs)), len(X)), np.stack(Bs)
    )
    model = ChainModel(data, Unknowns(T_cam_in_mount, T_board_in_mount, intr, 1.0), (0, 1, 2, 3, 4, 5, 6, 7, 8), True)
    J = model.jacobian(model.x0())
    try:
        cov = corner_noise_px**2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return PosePlan(visible, hidden, None, None, diagnostics.motion_report([T_hand_in_world[i] for i in visible]))
    G = np.eye(6)
    G[3:, 3:] = T_cam_in_mount[:3, :3]
    Gc = np.eye(6)
    Gc[3:, 3:] = T_board_in_mount[:3, :3]
    return PosePlan(
        visible,
        hidden,
        sigma_from_cov(G @ cov[:6, :6] @ G.T),
        sigma_from_cov(Gc @ cov[6:12, 6:12] @ Gc.T),
        diagnostics.motion_report([T_hand_in_world[i] for i in visible]),
    )
