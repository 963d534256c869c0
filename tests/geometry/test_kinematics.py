"""Joint names of a pose list against a robot model's (exocal.geometry.kinematics.joint_order)."""

from __future__ import annotations

import pytest


def test_joint_order_by_name_or_robot_prefix_never_by_a_bare_number() -> None:
    from types import SimpleNamespace

    from exocal.errors import ExocalError
    from exocal.geometry.kinematics import joint_order, panda

    arm = panda()
    assert joint_order(list(arm.joint_names), arm) == list(range(7))
    assert joint_order([f"fr3_joint{i}" for i in (3, 2, 1, 4, 5, 6, 7)], arm) == [2, 1, 0, 3, 4, 5, 6]
    assert joint_order([f"joint{i}" for i in range(1, 8)], arm) == list(range(7))
    elbow = SimpleNamespace(name="x", joint_names=["elbow_1", "elbow_2", "elbow_3"])
    with pytest.raises(ExocalError, match=r"do not name the joints of x: expected elbow_1, elbow_2, elbow_3"):
        joint_order(["wrist_1", "wrist_2", "wrist_3"], elbow)  # type: ignore[arg-type]
    with pytest.raises(ExocalError, match=r"poses\.json: joint_names"):
        joint_order([*arm.joint_names[:6], "panda_finger_joint1"], arm, "poses.json")
