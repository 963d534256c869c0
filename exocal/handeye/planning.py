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
    rotation_axis_world: Array | None = None  # (3,) the one axis all rotations share (None: not degenerate)

    def unconstrained(self) -> str | None:
        """Why the prediction is meaningless, or None: all hand rotations are about one axis."""
        if self.rotation_axis_world is None:
            return None
        d = self.rotation_axis_world
        k = int(np.argmax(np.abs(d)))
        return (
            f"unconstrained: all rotations are about one axis (near the world {'xyz'[k]} axis, "
            f"direction [{d[0]:+.2f}, {d[1]:+.2f}, {d[2]:+.2f}])"
        )

    def verdict(self) -> tuple[bool, list[str]]:
        """(good enough, messages naming what is missing)."""
        msgs: list[str] = []
        if self.sigma_camera is None and self.rotation_axis_world is None:
            return False, [f"only {len(self.visible)} poses show the whole board: need >= 3 (aim for 15+)"]
        why = self.unconstrained()
        if why is not None:
            return False, [f"{why}; add poses that rotate the hand about axes across it"]
        assert self.sigma_camera is not None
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


def single_rotation_axis(T_hand_in_world: Sequence[Array], ratio: float = diagnostics.MIN_AXIS_RATIO) -> Array | None:
    """(3,) the world direction every relative hand rotation is about, when they all share one axis; else None.

    The sign is chosen so that the largest component is positive (the same axis from any pose list order).
    """
    R = np.stack([np.asarray(T)[:3, :3] for T in T_hand_in_world])
    R_mean = se3.mean_rotation(R)
    rv = np.stack([se3.R_to_rotvec(Ri @ R_mean.T) for Ri in R])  # (N, 3) [rad] axes in the world frame
    w, V = np.linalg.eigh(rv.T @ rv)
    if w[-1] <= 0 or w[-2] / w[-1] >= ratio:
        return None
    d = V[:, -1]
    return d if d[int(np.argmax(np.abs(d)))] > 0 else -d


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
    axis = single_rotation_axis([T_hand_in_world[i] for i in visible])
    data = ChainData(
        np.tile(X, (len(Bs), 1)), np.zeros((len(X) * len(Bs), 2)), np.repeat(np.arange(len(Bs)), len(X)), np.stack(Bs)
    )
    model = ChainModel(data, Unknowns(T_cam_in_mount, T_board_in_mount, intr, 1.0), (0, 1, 2, 3, 4, 5, 6, 7, 8), True)
    J = model.jacobian(model.x0())
    try:
        cov = corner_noise_px**2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return PosePlan(
            visible, hidden, None, None, diagnostics.motion_report([T_hand_in_world[i] for i in visible]), axis
        )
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
        axis,
    )
