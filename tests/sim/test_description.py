"""DescriptionArm: URDF / MJCF forward kinematics through MuJoCo vs the built-in DH Panda; a URDF robot renders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from panda_urdf import panda_urdf

from exocal.errors import InputFileError
from exocal.geometry import kinematics
from exocal.schema import PoseList
from exocal.schema import json_io as io
from exocal.sim.camera import DEFAULT_CAMERA
from exocal.sim.description import DescriptionArm
from exocal.sim.panda_model import build_panda_spec
from exocal.sim.scene import RobotScene
from exocal.sim.yam import default_robot_xml
from exocal.vision import detect

PANDA_URDF = Path(__file__).resolve().parents[1] / "data" / "panda.urdf"
URDF_FK_TOL = 1e-9  # [m] and rotation entries: the URDF is written from the DH table with exact floats
XML_FK_TOL = 1e-5  # MjSpec.to_xml rounds quaternions to ~6 digits
N_RANDOM = 200


def _random_q(model: kinematics.RobotModel, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(model.lower_rad, model.upper_rad)


def test_checked_in_urdf_is_the_generated_one():
    assert PANDA_URDF.read_text() == panda_urdf()


def test_urdf_panda_fk_equals_the_dh_panda():
    arm = DescriptionArm(PANDA_URDF, "panda_link0", "panda_hand")
    dh = kinematics.panda()
    assert arm.joint_names == dh.joint_names
    np.testing.assert_array_equal(arm.lower_rad, dh.lower_rad)
    np.testing.assert_array_equal(arm.upper_rad, dh.upper_rad)
    assert arm.name == "description:panda.urdf"
    rng = np.random.default_rng(18)
    worst = 0.0
    for _ in range(N_RANDOM):
        q = _random_q(dh, rng)
        worst = max(worst, float(np.abs(arm.T_hand_in_world(q) - dh.T_hand_in_world(q)).max()))
    assert worst < URDF_FK_TOL


def test_base_link_other_than_the_root(tmp_path):
    """FK in a link other than the root: T_hand_in_link1 = inv(T_link1_in_base) T_hand_in_base."""
    arm = DescriptionArm(PANDA_URDF, "panda_link1", "panda_hand")
    assert arm.joint_names == tuple(f"panda_joint{i}" for i in range(2, 8))
    dh = kinematics.panda()
    q = np.array([0.3, -0.5, 0.2, -2.0, 0.1, 1.6, 0.7])
    T_link1 = dh.link_poses(q)[0]
    np.testing.assert_allclose(
        arm.T_hand_in_world(q[1:]), np.linalg.inv(T_link1) @ dh.T_hand_in_world(q), atol=URDF_FK_TOL
    )


@pytest.mark.slow
def test_mjcf_panda_and_yam(tmp_path):
    spec, _ = build_panda_spec("arm")
    xml = tmp_path / "arm.xml"
    xml.write_text(spec.to_xml())
    arm = DescriptionArm(xml, "world", "hand")
    assert arm.joint_names == tuple(f"arm_joint{i}" for i in range(1, 8))
    rng = np.random.default_rng(3)
    dh = kinematics.panda()
    for _ in range(20):
        q = _random_q(dh, rng)
        np.testing.assert_allclose(arm.T_hand_in_world(q), dh.T_hand_in_world(q), atol=XML_FK_TOL)
    yam = DescriptionArm(default_robot_xml(), "world", "link_6")
    assert yam.joint_names == tuple(f"joint{i}" for i in range(1, 7))
    with RobotScene(camera=DEFAULT_CAMERA.scaled(0.25), robot_xml=str(default_robot_xml()), hand_body="link_6") as s:
        for _ in range(10):
            q = _random_q(yam, rng)
            np.testing.assert_allclose(yam.T_hand_in_world(q), s.T_hand_in_world(q), atol=1e-12)


def test_bad_descriptions(tmp_path):
    with pytest.raises(InputFileError, match="robot description not found"):
        DescriptionArm(tmp_path / "none.urdf", "a", "b")
    txt = tmp_path / "arm.txt"
    txt.write_text("x")
    with pytest.raises(InputFileError, match=r"ending in \.urdf"):
        DescriptionArm(txt, "a", "b")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(InputFileError, match="cannot load the robot description"):
        DescriptionArm(bad, "a", "b")
    with pytest.raises(InputFileError, match=r"`hand_link`: no link 'gripper'; links: .*panda_hand"):
        DescriptionArm(PANDA_URDF, "panda_link0", "gripper")
    with pytest.raises(InputFileError, match="is not below `base_link`"):
        DescriptionArm(PANDA_URDF, "panda_hand", "panda_link3")
    arm = DescriptionArm(PANDA_URDF, "panda_link0", "panda_hand")
    with pytest.raises(Exception, match="expected 7 joints"):
        arm.T_hand_in_world([0.0, 0.1])


@pytest.mark.slow
def test_scene_renders_a_urdf_robot():
    """The sim with the URDF Panda: same board pose as the built-in Panda, and the board is detected."""
    q = np.array(io.load_model(PoseList, "examples/panda_calib_poses.json").poses[0])
    cam = DEFAULT_CAMERA.scaled(0.5)
    with RobotScene(camera=cam, robot_xml=str(PANDA_URDF), hand_body="panda_hand") as s, RobotScene(camera=cam) as p:
        assert s.joint_names == kinematics.panda().joint_names
        np.testing.assert_allclose(s.T_board_in_world_at(q), p.T_board_in_world_at(q), atol=URDF_FK_TOL)
        obs, _ = detect.detect_board(s.render(q), s.board)
        assert len(obs.ids) == 16
