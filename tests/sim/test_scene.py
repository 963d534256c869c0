"""RobotScene: render_view / segmentation / board visibility, --robot-xml swap, input errors."""

from __future__ import annotations

import numpy as np
import pytest

from exocal.errors import ExocalError, InputFileError
from exocal.geometry import kinematics, se3
from exocal.schema import PoseList
from exocal.schema import json_io as io
from exocal.sim.camera import DEFAULT_CAMERA, scale_K
from exocal.sim.panda_model import build_panda_spec
from exocal.sim.scene import DEFAULT_T_BOARD_IN_HAND, RobotScene
from exocal.vision import detect, pnp

pytestmark = pytest.mark.slow

CAM = DEFAULT_CAMERA.scaled(0.5)
VIEW_TOL_PX = 0.1  # median corner error of render_view vs OpenCV projection
XML_FK_TOL = 1e-5  # [m], rotation entries
Q = np.array(io.load_model(PoseList, "examples/panda_calib_poses.json").poses[0])


@pytest.fixture(scope="module")
def scene():
    s = RobotScene(camera=CAM)
    yield s
    s.close()


def test_default_board_mount_is_not_trivial():
    T = DEFAULT_T_BOARD_IN_HAND
    assert se3.is_rigid(T)
    assert 0.06 <= T[2, 3] <= 0.1  # along the hand z
    assert np.linalg.norm(T[:2, 3]) > 0.05  # beside the gripper
    assert np.degrees(se3.rotation_angle_rad(T[:3, :3])) > 30
    assert np.all(np.abs(np.abs(T[:3, :3]) - np.round(np.abs(T[:3, :3]))) > 1e-3)  # no axis-aligned entries


def test_render_view_at_scene_camera_equals_render(scene):
    a = scene.render(Q)
    b = scene.render_view(Q, CAM.T_cam_in_world, CAM.K, CAM.image_size)
    assert a.shape == (540, 960, 3)
    assert np.mean(np.abs(a.astype(int) - b.astype(int))) < 0.05


def test_render_view_other_camera_and_board_hidden(scene):
    size = (640, 480)
    K = scale_K(CAM.K, CAM.image_size, (960, 540))
    K[0, 2], K[1, 2] = 330.0, 236.0
    T_board = scene.T_board_in_world_at(Q)
    # a camera 0.45 m in front of the board, looking at it (markers ~50 px)
    eye = T_board[:3, 3] + 0.45 * T_board[:3, 2] + 0.05 * T_board[:3, 0]
    from exocal.sim.camera import look_at

    T_cam = look_at(eye, T_board[:3, 3])
    img = scene.render_view(Q, T_cam, K, size)
    assert img.shape == (480, 640, 3)
    obs, _ = detect.detect_board(img, scene.board)
    assert len(obs.ids) == 16
    # the off-centre K and another size are honoured exactly (overlays at a solved camera rely on it)
    proj = pnp.project(obs.object_points_m, se3.invert(T_cam) @ T_board, K, np.zeros(5))
    err = obs.image_points_px - proj
    assert np.median(np.linalg.norm(err, axis=1)) < VIEW_TOL_PX
    assert np.all(np.abs(err.mean(axis=0)) < 0.05)
    hidden = scene.render_view(Q, T_cam, K, size, board=False)
    obs_hidden, _ = detect.detect_board(hidden, scene.board)
    assert len(obs_hidden.ids) == 0


def test_segmentation_marks_robot_not_board_or_background(scene):
    mask = scene.segmentation(Q, CAM.T_cam_in_world, CAM.K, CAM.image_size)
    assert mask.shape == (540, 960) and mask.dtype == bool
    assert 0.005 < mask.mean() < 0.5
    # the hand origin projects onto the robot; the board centre is not robot; the image corner is floor/sky
    T_hand = kinematics.panda().T_hand_in_world(Q)
    T_cam_from_world = se3.invert(CAM.T_cam_in_world)
    for p, want in ((T_hand[:3, 3], True), (scene.T_board_in_world_at(Q)[:3, 3], False)):
        pc = se3.transform_points(T_cam_from_world, p)[0]
        u, v = (CAM.K @ (pc / pc[2]))[:2]
        assert mask[round(v), round(u)] == want
    assert not mask[0, 0] and not mask[-1, -1]
    with_board = scene.segmentation(Q, CAM.T_cam_in_world, CAM.K, CAM.image_size, include_board=True)
    assert with_board.sum() > mask.sum()


def test_robot_xml_swap(tmp_path, scene):
    spec, _ = build_panda_spec("arm")
    xml = tmp_path / "arm.xml"
    xml.write_text(spec.to_xml())
    with RobotScene(camera=CAM, robot_xml=str(xml), hand_body="hand") as s:
        assert s.joint_names == tuple(f"arm_joint{i}" for i in range(1, 8))
        # to_xml rounds quaternions to 6 digits, so this copy of the Panda is exact to ~1e-6 only
        np.testing.assert_allclose(s.T_hand_in_world(Q), kinematics.panda().T_hand_in_world(Q), atol=XML_FK_TOL)
        obs, _ = detect.detect_board(s.render(Q), s.board)
        assert len(obs.ids) == 16


def test_bad_inputs(tmp_path):
    with pytest.raises(ExocalError, match="needs `hand_body`"):
        RobotScene(robot_xml=str(tmp_path / "x.xml"))
    with pytest.raises(ExocalError, match="needs `robot_xml`"):
        RobotScene(hand_body="link7")
    with pytest.raises(InputFileError, match="cannot load MJCF"):
        RobotScene(robot_xml=str(tmp_path / "missing.xml"), hand_body="hand")
    spec, _ = build_panda_spec()
    xml = tmp_path / "p.xml"
    xml.write_text(spec.to_xml())
    with pytest.raises(InputFileError, match=r"no body 'gripper'.*panda_link7"):
        RobotScene(robot_xml=str(xml), hand_body="gripper")
    with pytest.raises(ExocalError, match="expected eye_to_hand or eye_in_hand"):
        RobotScene(mode="hand")  # type: ignore[arg-type]


def test_wrong_joint_count_is_an_error(scene):
    with pytest.raises(ExocalError, match="expected 7 joints"):
        scene.T_hand_in_world(np.zeros(6))


def test_place_board_gives_the_model_of_a_scene_built_with_that_board(scene):
    """What the overlay picture of `solve --sim` relies on: the capture's scene with its board moved to
    the solved pose is the scene the picture would otherwise build (board body and bracket alike)."""
    T_new = DEFAULT_T_BOARD_IN_HAND @ se3.make_T(se3.rpy_to_R([0.1, -0.05, 0.2]), [0.01, -0.02, 0.005])
    names = ("body_pos", "body_quat", "geom_pos", "geom_quat", "geom_size", "geom_rbound", "geom_aabb")
    before = {name: np.array(getattr(scene.model, name)) for name in names}
    with RobotScene(camera=CAM, T_board_in_hand=T_new) as fresh:  # compared as models: nothing rendered
        try:
            scene.place_board(T_new)
            for name in names:
                np.testing.assert_allclose(getattr(scene.model, name), getattr(fresh.model, name), atol=1e-9)
            np.testing.assert_allclose(scene.T_board_in_world_at(Q), fresh.T_board_in_world_at(Q), atol=1e-12)
            np.testing.assert_array_equal(scene.T_board_in_hand, T_new)
        finally:
            scene.place_board(DEFAULT_T_BOARD_IN_HAND)
    for name, want in before.items():
        np.testing.assert_allclose(getattr(scene.model, name), want, atol=1e-12)
    with pytest.raises(ExocalError, match="rigid"):
        scene.place_board(np.eye(3))


def test_place_board_in_eye_in_hand_moves_the_world_board():
    T_new = se3.make_T(se3.rpy_to_R([0.0, 0.1, -0.4]), [0.45, 0.1, 0.01])
    with RobotScene(camera=CAM, mode="eye_in_hand") as s:
        s.place_board(T_new)
        np.testing.assert_allclose(s.T_board_in_world_at(Q), T_new, atol=1e-12)
        np.testing.assert_array_equal(s.T_board_in_world, T_new)
