"""Settings of a rosbridge robot link (docs/formats.md) and the mapping of measured joint states."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exocal.geometry.se3 import Array

DEFAULT_HOST = "localhost"
DEFAULT_PORT = 9090
DEFAULT_STATE_TOPIC = "/joint_states"
DEFAULT_COMMAND_TOPIC = "/gello/joint_states"
JOINT_STATE_TYPE = "sensor_msgs/JointState"
JOINT_NAME_SETS = {"panda": "panda_joint{}", "fr3": "fr3_joint{}"}


def resolve_joint_names(spec: str, n_joints: int) -> tuple[str, ...]:
    """``panda`` -> panda_joint1..n, ``fr3`` -> fr3_joint1..n, or a comma list of exactly ``n_joints`` names."""
    text = spec.strip()
    if text in JOINT_NAME_SETS:
        return tuple(JOINT_NAME_SETS[text].format(i) for i in range(1, n_joints + 1))
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    if len(names) != n_joints or len(set(names)) != len(names):
        raise ValueError(
            f"`joint_names`: expected 'panda', 'fr3' or a comma list of {n_joints} distinct names, got '{spec}'"
        )
    return names


def join_topic(namespace: str, topic: str) -> str:
    """``/ns`` + ``/joint_states`` -> ``/ns/joint_states``; an empty namespace keeps the topic (made absolute)."""
    t = "/" + topic.strip().lstrip("/")
    ns = namespace.strip().strip("/")
    return f"/{ns}{t}" if ns else t


@dataclass(frozen=True)
class LinkConfig:
    """Where the bridge is and which topics/joint names to use."""

    joint_names: tuple[str, ...]
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT
    timeout_s: float = 5.0
    state_topic: str = DEFAULT_STATE_TOPIC
    command_topic: str = DEFAULT_COMMAND_TOPIC
    namespace: str = ""
    stale_s: float = 0.5
    transport: str | None = "asyncio"

    @property
    def state_topic_full(self) -> str:
        return join_topic(self.namespace, self.state_topic)

    @property
    def command_topic_full(self) -> str:
        return join_topic(self.namespace, self.command_topic)


def map_joint_state(names: Sequence[str] | None, positions: Sequence[float], joint_names: Sequence[str]) -> Array:
    """(n,) [rad] in ``joint_names`` order from a JointState's ``name``/``position``.

    By name when the message has names (extra joints such as fingers are ignored), by order
    when it has none; raises ValueError (what was expected and found) otherwise.
    """
    pos = [float(p) for p in positions]
    n = len(joint_names)
    if names:
        if len(names) != len(pos):
            raise ValueError(f"JointState has {len(names)} names but {len(pos)} positions")
        index = {name: i for i, name in enumerate(names)}
        missing = [j for j in joint_names if j not in index]
        if missing:
            shown = ", ".join(list(names)[:9]) + (", ..." if len(names) > 9 else "")
            raise ValueError(
                f"JointState names ({shown}) lack {', '.join(missing)} of the expected {', '.join(joint_names)}; "
                "see `joint_names`"
            )
        return np.array([pos[index[j]] for j in joint_names], dtype=np.float64)
    if len(pos) != n:
        raise ValueError(f"JointState without names has {len(pos)} positions, expected {n} ({', '.join(joint_names)})")
    return np.array(pos, dtype=np.float64)


def joint_state_command(joint_names: Sequence[str], q_rad: Array) -> dict[str, object]:
    """The JSON body of a ``sensor_msgs/JointState`` command: positions only, in model order.

    The header has no ``stamp`` on purpose: rosbridge (ROS 1 and ROS 2 ``message_conversion``)
    sets every ``std_msgs/Header`` stamp to the bridge's own clock *before* copying the fields
    present in the JSON, so an absent stamp becomes "now" on the robot's clock, while a stamp
    of 0 would be kept and make the follower drop the message as older than 0.5 s.
    """
    return {
        "header": {"frame_id": ""},
        "name": list(joint_names),
        "position": [float(v) for v in q_rad],
        "velocity": [],
        "effort": [],
    }
