"""The TF tree of the simulated arm, as ``tf2_msgs/TFMessage`` bodies (what robot_state_publisher sends).

For a DH arm named ``P`` (e.g. the Panda): ``world`` -> ``P_link0`` (static, identity), ``P_link{i-1}``
-> ``P_link{i}`` for every joint (on ``/tf``, from the joints), ``P_link{n}`` -> ``P_hand`` (static).
Any other RobotModel gets one moving edge: ``world`` -> ``P_hand`` (its FK). So the pose of
``P_hand`` in ``world`` is the model's ``T_hand_in_world`` either way.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from exocal.geometry import kinematics, se3
from exocal.geometry.tf_tree import StampedTransform
from exocal.robot.tf_publish import transform_msg

WORLD_FRAME = "world"


def frame_prefix(model: kinematics.RobotModel) -> str:
    return model.name.split(":")[-1].split(".")[0]


def hand_frame(model: kinematics.RobotModel) -> str:
    return f"{frame_prefix(model)}_hand"


def static_edges(model: kinematics.RobotModel) -> list[StampedTransform]:
    p = frame_prefix(model)
    if isinstance(model, kinematics.DHArm):
        n = len(model.joint_names)
        return [
            StampedTransform(WORLD_FRAME, f"{p}_link0", np.eye(4), None),
            StampedTransform(f"{p}_link{n}", f"{p}_hand", model.T_hand_in_last, None),
        ]
    return []


def moving_edges(model: kinematics.RobotModel, q_rad: ArrayLike, stamp_s: float) -> list[StampedTransform]:
    """Edges from (n,) joints [rad], stamped ``stamp_s`` [Unix s]."""
    p = frame_prefix(model)
    if isinstance(model, kinematics.DHArm):
        links = model.link_poses(q_rad)
        out, T_prev = [], np.eye(4)
        for i, T in enumerate(links, start=1):
            out.append(StampedTransform(f"{p}_link{i - 1}", f"{p}_link{i}", se3.invert(T_prev) @ T, stamp_s))
            T_prev = T
        return out
    return [StampedTransform(WORLD_FRAME, hand_frame(model), model.T_hand_in_world(q_rad), stamp_s)]


def _stamp(stamp_s: float | None) -> dict[str, int]:
    ns = round((0.0 if stamp_s is None else stamp_s) * 1e9)
    return {"secs": ns // 1_000_000_000, "nsecs": ns % 1_000_000_000}


def tf_message(edges: list[StampedTransform], stamp_s: float | None = None) -> dict[str, Any]:
    """A TFMessage body; static edges are stamped ``stamp_s`` (their stamp is ignored by listeners)."""
    stamps = [_stamp(e.stamp_s if e.stamp_s is not None else stamp_s) for e in edges]
    return {
        "transforms": [
            transform_msg(e.parent, e.child, e.T_child_in_parent, st) for e, st in zip(edges, stamps, strict=True)
        ]
    }
