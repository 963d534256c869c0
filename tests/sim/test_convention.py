"""The camera convention of the simulator: OpenCV projections of the true board land on the render.

Corners come from exocal.detect with its straight-edge corner fits (``corner_refine="edge"``, the
default); OpenCV's cornerSubPix corners (pulled ~0.2-0.3 px into each marker) are reported and
loosely bounded.
"""

from __future__ import annotations

import numpy as np
import pytest

from exocal.geometry import kinematics, se3
from exocal.schema import PoseList
from exocal.schema import json_io as io
from exocal.sim.camera import DEFAULT_CAMERA
from exocal.sim.scene import RobotScene
from exocal.vision import detect, pnp

pytestmark = pytest.mark.slow

CONVENTION_TOL_PX = 0.1  # median corner error (edge-fitted corners vs OpenCV projection)
OFFSET_TOL_PX = 0.03  # |mean offset|: a half-pixel or principal-point sign error would show ~0.5 px or more
SCALED_TOL_PX = 0.15  # at 810p markers are ~42 px: edge fits are a little less precise
ARUCO_TOL_PX = 0.6  # ArUco subpix corners (biased inwards ~0.3 px), sanity bound only
EXAMPLE = "examples/panda_calib_poses.json"
#: eye_in_hand: a pose looking down at the default world board (~0.43 m away).
EYE_IN_HAND_Q = [0.32, -0.048, -0.051, -2.188, -0.411, 2.071, -0.353]


@pytest.fixture(scope="module")
def scene():
    s = RobotScene()
    yield s
    s.close()


def observe(image, board, corner_refine):
    det = detect.detect_markers(image, board.dictionary, refine_boards=[board], corner_refine=corner_refine)
    obs = detect.observe(det, board)
    assert len(obs.ids) == len(board.ids), f"only {len(obs.ids)} of {len(board.ids)} markers detected"
    return obs


def corner_errors(image, board, T_board_in_cam, K, scale=1.0):
    """(edge-fitted errors (N,) [px], their mean offset (2,) [px], cornerSubPix errors (N,) [px])."""
    errs = []
    for method in ("edge", "subpix"):
        obs = observe(image, board, method)
        proj = pnp.project(obs.object_points_m * scale, T_board_in_cam, K, np.zeros(5))
        errs.append(obs.image_points_px - proj)
    d_edge, d_subpix = errs
    return np.linalg.norm(d_edge, axis=1), d_edge.mean(axis=0), np.linalg.norm(d_subpix, axis=1)


def biggest_board_pose(scene) -> np.ndarray:
    poses = io.load_model(PoseList, EXAMPLE).poses
    arm = kinematics.panda()
    cam = scene.camera
    dist = [(se3.invert(cam.T_cam_in_world) @ arm.T_hand_in_world(q) @ scene.T_board_in_hand)[2, 3] for q in poses]
    return np.array(poses[int(np.argmin(dist))])


def test_eye_to_hand_projection_matches_render_at_1080p(scene):
    q = biggest_board_pose(scene)
    image = scene.render(q)
    assert image.shape == (1080, 1920, 3) and image.dtype == np.uint8
    cam = DEFAULT_CAMERA
    # ground truth from the pure-numpy kinematics, not from the renderer
    T_board_in_cam = se3.invert(cam.T_cam_in_world) @ kinematics.panda().T_hand_in_world(q) @ scene.T_board_in_hand
    err, offset, aruco = corner_errors(image, scene.board, T_board_in_cam, cam.K)
    print(
        f"\nconvention 1080p: median {np.median(err):.4f} px, max {err.max():.4f} px, mean offset {offset}, "
        f"cornerSubPix median {np.median(aruco):.3f} px"
    )
    assert np.median(err) < CONVENTION_TOL_PX
    assert np.all(np.abs(offset) < OFFSET_TOL_PX)
    assert np.median(aruco) < ARUCO_TOL_PX


def test_board_exposure_not_saturated(scene):
    q = biggest_board_pose(scene)
    image = scene.render(q)
    obs, _ = detect.detect_board(image, scene.board)
    pts = obs.image_points_px.reshape(-1, 4, 2)
    x0, y0 = np.floor(pts.reshape(-1, 2).min(axis=0)).astype(int)
    x1, y1 = np.ceil(pts.reshape(-1, 2).max(axis=0)).astype(int)
    gray = detect.to_gray(image)[y0:y1, x0:x1].astype(float)
    white = np.percentile(gray, 99.5)
    print(f"\nboard white (p99.5) {white:.0f} DN, max {gray.max():.0f}, black (p1) {np.percentile(gray, 1):.0f}")
    assert 150 < white < 250
    assert gray.max() < 252


def test_scaled_camera_and_board_scale_keep_convention():
    scale = 1.07  # board printed 7 % larger than its spec
    cam = DEFAULT_CAMERA.scaled(0.75)
    with RobotScene(camera=cam, board_scale=scale) as s:
        q = biggest_board_pose(s)
        image = s.render(q)
        assert image.shape == (810, 1440, 3)
        T = se3.invert(cam.T_cam_in_world) @ s.T_hand_in_world(q) @ s.T_board_in_hand
        err, offset, _ = corner_errors(image, s.board, T, cam.K, scale=scale)
        print(f"\n810p, board x{scale}: median {np.median(err):.4f} px, mean offset {offset}")
        assert np.median(err) < SCALED_TOL_PX
        # a wrong K scaling ((c + 0.5) s - 0.5) would shift everything by >= 0.125 px
        assert np.all(np.abs(offset) < 2 * OFFSET_TOL_PX)
        obs, _ = detect.detect_board(image, s.board)
        unscaled = pnp.project(obs.object_points_m, T, cam.K, np.zeros(5))
        assert np.median(np.linalg.norm(obs.image_points_px - unscaled, axis=1)) > 5 * CONVENTION_TOL_PX


def test_eye_in_hand_projection_matches_render():
    with RobotScene(mode="eye_in_hand") as s:
        q = np.array(EYE_IN_HAND_Q)
        T_cam_in_world = kinematics.panda().T_hand_in_world(q) @ s.T_cam_in_hand
        np.testing.assert_allclose(s.T_cam_in_world_at(q), T_cam_in_world, atol=1e-6)
        image = s.render(q)
        T_board_in_cam = se3.invert(T_cam_in_world) @ s.T_board_in_world
        err, offset, _ = corner_errors(image, s.board, T_board_in_cam, s.camera.K)
        print(f"\neye_in_hand: median {np.median(err):.4f} px, mean offset {offset}")
        assert np.median(err) < CONVENTION_TOL_PX
        assert np.all(np.abs(offset) < OFFSET_TOL_PX)
