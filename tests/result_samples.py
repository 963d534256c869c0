"""Small valid exocal results (calibration.json both modes, pool_pnp.json, bimanual.json) with random poses."""

from __future__ import annotations

import math

import numpy as np

from exocal import __version__, boards
from exocal.geometry import se3
from exocal.schema import BimanualResult, CalibrationResult, PoolPnpResult, PoseSigma

K = [[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]
SIGMA = PoseSigma(pos_mm=0.1, rot_deg=0.01, pos_xyz_mm=(0.1, 0.1, 0.1), rot_xyz_deg=(0.01, 0.01, 0.01))


def calibration(rng: np.random.Generator, mode: str = "eye_to_hand") -> CalibrationResult:
    A, C = se3.random_pose(rng, 1.5), se3.random_pose(rng, 0.2)
    poses = (
        {"T_cam_world": A.tolist(), "T_hand_board": C.tolist()}
        if mode == "eye_to_hand"
        else {"T_cam_hand": A.tolist(), "T_world_board": C.tolist()}
    )
    return CalibrationResult(
        exocal_version=__version__,
        mode=mode,  # type: ignore[arg-type]
        K=K,
        dist=[0.0] * 5,
        image_size=(1920, 1080),
        captured_at=None,
        n_poses_used=20,
        rms_reprojection_px=0.1,
        board=boards.load_board("even-larger-4x4"),
        uncertainty={},
        frames=[],
        **poses,
    )


def pool(rng: np.random.Generator, arm: str = "arm2", camera: str = "scene") -> PoolPnpResult:
    return PoolPnpResult(
        exocal_version=__version__,
        arm=arm,
        camera=camera,
        T_cam_in_base=se3.random_pose(rng, 1.5).tolist(),
        K=K,
        dist=[0.0] * 5,
        image_size=(1920, 1080),
        n_frames_seen=30,
        n_frames_detected=30,
        n_frames_used=10,
        pooled_rms_px=0.1,
        single_frame_pos_spread_mm=0.2,
        uncertainty=SIGMA,
        frames_used=[],
    )


def bimanual(rng: np.random.Generator) -> BimanualResult:
    left, right = pool(rng, "arm2"), pool(rng, "arm1")
    T_rl = np.asarray(left.T_cam_in_base) @ se3.invert(np.asarray(right.T_cam_in_base))
    return BimanualResult(
        exocal_version=__version__,
        world="arm2",
        arms={"arm2": left, "arm1": right},
        T_right_base_in_left_base=T_rl.tolist(),
    )


# --- independent parsers' maths (ROS conventions written out, not exocal's) ----------------


def _Rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _Ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _Rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def T_from_xyz_rpy(xyz, rpy) -> np.ndarray:
    """URDF/ROS: fixed-axis roll about x, then pitch about y, then yaw about z."""
    T = np.eye(4)
    T[:3, :3] = _Rz(rpy[2]) @ _Ry(rpy[1]) @ _Rx(rpy[0])
    T[:3, 3] = xyz
    return T


def T_from_xyz_quat_xyzw(xyz, q) -> np.ndarray:
    x, y, z, w = q
    assert abs(x * x + y * y + z * z + w * w - 1.0) < 1e-12
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, xyz
    return T


def quat_xyzw(R) -> np.ndarray:
    """ROS quaternion x, y, z, w (w >= 0) of a rotation matrix, by scipy (independent of exocal)."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_quat()
    return q if q[3] >= 0 else -q
