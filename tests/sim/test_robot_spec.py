"""robot_spec: the built-in Panda or an MJCF file, its hand body and the joints above the hand."""

from __future__ import annotations

import mujoco
import pytest

from exocal.errors import ExocalError, InputFileError
from exocal.sim.panda_model import HAND_BODY, build_panda_spec
from exocal.sim.robot_spec import robot_spec


def test_built_in_panda_and_its_hand():
    spec, hand, joint_filter = robot_spec(None, None)
    assert hand.name == HAND_BODY
    model = spec.compile()
    assert all(joint_filter(model, j) for j in range(model.njnt))


def test_an_mjcf_arm_counts_only_the_joints_above_its_hand(tmp_path):
    spec, _ = build_panda_spec("arm")
    xml = tmp_path / "arm.xml"
    xml.write_text(spec.to_xml())
    loaded, hand, joint_filter = robot_spec(str(xml), "arm_link5")
    assert hand.name == "arm_link5"
    model = loaded.compile()
    above = [model.joint(j).name for j in range(model.njnt) if joint_filter(model, j)]
    assert above == [f"arm_joint{i}" for i in range(1, 6)]
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "arm_link5") >= 0


def test_bad_robot_arguments(tmp_path):
    with pytest.raises(ExocalError, match="needs `robot_xml`"):
        robot_spec(None, "link7")
    with pytest.raises(ExocalError, match="needs `hand_body`"):
        robot_spec(str(tmp_path / "x.xml"), None)
    with pytest.raises(InputFileError, match="file not found"):
        robot_spec(str(tmp_path / "missing.xml"), "hand")
