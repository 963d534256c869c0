"""Joint names, topics, measured-state mapping and the command message of the rosbridge link."""

import numpy as np
import pytest

from exocal.robot.config import LinkConfig, join_topic, joint_state_command, map_joint_state, resolve_joint_names

NAMES = tuple(f"panda_joint{i}" for i in range(1, 8))


def test_resolve_joint_names():
    assert resolve_joint_names("panda", 7) == NAMES
    assert resolve_joint_names("fr3", 7)[6] == "fr3_joint7"
    assert resolve_joint_names("a, b,c", 3) == ("a", "b", "c")
    with pytest.raises(ValueError, match="comma list of 7"):
        resolve_joint_names("a,b", 7)
    with pytest.raises(ValueError, match="distinct"):
        resolve_joint_names("a,a,b", 3)


def test_topics_with_namespace():
    assert join_topic("", "/joint_states") == "/joint_states"
    assert join_topic("/left/", "gello/joint_states") == "/left/gello/joint_states"
    cfg = LinkConfig(joint_names=NAMES, namespace="arm1")
    assert cfg.state_topic_full == "/arm1/joint_states"
    assert cfg.command_topic_full == "/arm1/gello/joint_states"


def test_measured_state_mapped_by_name_ignoring_extra_joints():
    q = np.arange(7) * 0.1
    names = ["panda_finger_joint1", *reversed(NAMES), "panda_finger_joint2"]
    positions = [0.04, *q[::-1], 0.04]
    assert np.allclose(map_joint_state(names, positions, NAMES), q)


def test_measured_state_by_order_and_count_checked():
    q = np.arange(7) * 0.1
    assert np.allclose(map_joint_state([], q.tolist(), NAMES), q)
    with pytest.raises(ValueError, match="has 9 positions, expected 7"):
        map_joint_state(None, [0.0] * 9, NAMES)
    with pytest.raises(ValueError, match=r"lack panda_joint7 of the expected panda_joint1, .*, panda_joint7; see"):
        map_joint_state(list(NAMES[:6]), [0.0] * 6, NAMES)
    with pytest.raises(ValueError, match="7 names but 6 positions"):
        map_joint_state(list(NAMES), [0.0] * 6, NAMES)


def test_command_is_positions_only_in_model_order_with_bridge_stamped_header():
    q = np.linspace(-1, 1, 7)
    msg = joint_state_command(NAMES, q)
    assert msg["position"] == q.tolist()
    assert msg["name"] == list(NAMES)
    assert msg["velocity"] == [] and msg["effort"] == []
    assert "stamp" not in msg["header"]  # rosbridge fills it with its own clock
