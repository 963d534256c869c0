"""conventions: OpenCV rvec/tvec, the MuJoCo camera flip, MuJoCo pinhole, and the one board-frame conversion."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from exocal import boards
from exocal.geometry import conventions, se3

SEED = 7
TOL = 1e-10
PX_TOL = 1e-9  # projections through the same math [px]
F32_TOL_M = 1e-8  # OpenCV stores GridBoard object points as float32 (~3e-9 m rounding at 0.05 m)


def test_rvec_tvec_matches_cv2_rodrigues() -> None:
    rng = np.random.default_rng(SEED)
    for _ in range(30):
        rvec = rng.uniform(-2.0, 2.0, size=3)
        tvec = rng.uniform(-1.0, 1.0, size=3)
        T = conventions.rvec_tvec_to_T(rvec, tvec)
        R_cv, _ = cv2.Rodrigues(rvec.reshape(3, 1))
        np.testing.assert_allclose(T[:3, :3], R_cv, atol=TOL)
        np.testing.assert_allclose(T[:3, 3], tvec, atol=TOL)
        r_back, t_back = conventions.T_to_rvec_tvec(T)
        assert r_back.shape == (3, 1) and t_back.shape == (3, 1)
        np.testing.assert_allclose(cv2.Rodrigues(r_back)[0], R_cv, atol=TOL)
        np.testing.assert_allclose(t_back.ravel(), tvec, atol=TOL)


def test_rvec_tvec_is_object_in_camera_for_projectpoints() -> None:
    """cv2.projectPoints(p_obj, rvec, tvec) == K @ (T_object_in_cam @ p_obj)."""
    rng = np.random.default_rng(SEED)
    K = np.array([[900.0, 0, 640], [0, 910.0, 360], [0, 0, 1]])
    T_obj_in_cam = se3.make_T(se3.rotvec_to_R(rng.normal(scale=0.3, size=3)), [0.05, -0.02, 0.8])
    p_obj = rng.uniform(-0.05, 0.05, size=(6, 3))
    rvec, tvec = conventions.T_to_rvec_tvec(T_obj_in_cam)
    uv_cv, _ = cv2.projectPoints(p_obj, rvec, tvec, K, np.zeros(5))
    p_cam = se3.transform_points(T_obj_in_cam, p_obj)
    uv = (p_cam @ K.T)[:, :2] / p_cam[:, 2:]
    np.testing.assert_allclose(uv_cv.reshape(-1, 2), uv, atol=PX_TOL)


def test_cv_mj_camera_flip_is_an_involution_and_maps_view_axis() -> None:
    rng = np.random.default_rng(SEED)
    for _ in range(10):
        T_mj = se3.random_pose(rng)
        T_cv = conventions.T_cvcam_from_mjcam(T_mj)
        assert se3.is_rigid(T_cv)
        np.testing.assert_allclose(conventions.T_mjcam_from_cvcam(T_cv), T_mj, atol=TOL)
        np.testing.assert_allclose(conventions.T_cvcam_from_mjcam(T_cv), T_mj, atol=TOL)
        np.testing.assert_array_equal(T_cv[:3, 3], T_mj[:3, 3])  # same optical centre
        # MuJoCo looks along its -z, OpenCV along its +z: the same world direction
        np.testing.assert_allclose(T_mj[:3, :3] @ [0, 0, -1], T_cv[:3, :3] @ [0, 0, 1], atol=TOL)
        # MuJoCo y is up in the image, OpenCV y is down
        np.testing.assert_allclose(T_mj[:3, :3] @ [0, 1, 0], T_cv[:3, :3] @ [0, -1, 0], atol=TOL)
        np.testing.assert_allclose(T_mj[:3, :3] @ [1, 0, 0], T_cv[:3, :3] @ [1, 0, 0], atol=TOL)
    T_in = se3.random_pose(rng)
    before = T_in.copy()
    conventions.T_cvcam_from_mjcam(T_in)
    np.testing.assert_array_equal(T_in, before)  # input not modified


def test_mj_quaternion_is_wxyz() -> None:
    R = se3.rotvec_to_R([0.0, 0.0, np.pi / 2])
    q = conventions.mj_quat_wxyz_from_R(R)
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=TOL)
    np.testing.assert_allclose(se3.quat_wxyz_to_R(q), R, atol=TOL)


def test_mj_principal_pixel() -> None:
    K = np.array([[600.0, 0, 330.5], [0, 600.0, 235.0], [0, 0, 1]])
    px, py = conventions.mj_principal_pixel(K, (640, 480))
    assert (px, py) == pytest.approx(((640 - 1) / 2 - 330.5, (480 - 1) / 2 - 235.0))
    assert conventions.mj_principal_pixel([[1, 0, 319.5], [0, 1, 239.5], [0, 0, 1]], (640, 480)) == (0.0, 0.0)


@pytest.mark.parametrize("name", ["large-6x6", "hand-4x2", "coarse-3x3-arm1"])
def test_gridboard_objpoints_map_to_exocal_corners(name: str) -> None:
    spec = boards.load_board(name)
    width_m, height_m = boards.extent_m(spec)
    # OpenCV's GridBoard frame: origin at the first marker's top-left corner, x right, y down, z into the print
    T = se3.make_T(np.diag([1.0, -1.0, -1.0]), [-width_m / 2.0, height_m / 2.0, 0.0])
    assert se3.is_rigid(T)
    grid = boards.cv_grid_board(spec)
    obj = np.asarray(grid.getObjPoints(), dtype=np.float64)  # (N, 4, 3) [m] in OpenCV's board frame
    grid_ids = np.asarray(grid.getIds()).ravel().tolist()
    assert grid_ids == spec.ids
    geo = boards.geometry(spec)
    for k, marker_id in enumerate(grid_ids):
        np.testing.assert_allclose(
            se3.transform_points(T, obj[k]), geo.corners_by_id[marker_id], atol=F32_TOL_M, rtol=0
        )
    # exocal board frame: z out of the print = OpenCV's -z (into the print)
    np.testing.assert_allclose(T[:3, :3] @ [0, 0, 1], [0, 0, -1], atol=TOL)


def test_docs_frames_worked_example() -> None:
    """The hand-computed chain of docs/frames.md: marker 242's corners of hand-4x2 in pixels."""
    from exocal.vision import pnp

    T_cam_in_world = se3.make_T([[0, 0, -1], [1, 0, 0], [0, -1, 0]], [1.0, 0.0, 0.5])
    T_hand_in_world = se3.make_T([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], [0.5, 0.0, 0.4])
    T_board_in_hand = se3.make_T([[0, -1, 0], [1, 0, 0], [0, 0, 1]], [0.0, 0.0, 0.05])
    K = np.array([[900.0, 0, 640], [0, 900.0, 360], [0, 0, 1]])
    T_board_in_cam = se3.invert(T_cam_in_world) @ T_hand_in_world @ T_board_in_hand
    np.testing.assert_allclose(T_board_in_cam, se3.make_T(np.diag([1.0, -1.0, -1.0]), [0, 0.1, 0.45]), atol=TOL)
    corners = boards.geometry(boards.load_board("hand-4x2")).corners_by_id[242]
    p_world = se3.transform_points(T_hand_in_world @ T_board_in_hand, corners[:1])
    np.testing.assert_allclose(p_world, [[0.55, -0.086, 0.442]], atol=TOL)
    uv = pnp.project(corners, T_board_in_cam, K, np.zeros(5))
    np.testing.assert_allclose(uv, [[468, 476], [548, 476], [548, 556], [468, 556]], atol=PX_TOL)


def test_ros_quaternion_is_xyzw_with_nonnegative_w():
    from scipy.spatial.transform import Rotation

    from exocal.geometry import conventions, se3

    rng = np.random.default_rng(11)
    for _ in range(50):
        R = se3.random_pose(rng)[:3, :3]
        q = conventions.ros_quat_xyzw_from_R(R)
        assert q[3] >= 0
        np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), R, atol=1e-12)  # scipy's order is x, y, z, w
    np.testing.assert_allclose(conventions.ros_quat_xyzw_from_R(np.eye(3)), [0, 0, 0, 1])
