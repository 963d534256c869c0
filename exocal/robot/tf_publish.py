"""Static transforms to a robot over rosbridge: ``tf2_msgs/TFMessage`` on ``/tf_static`` (roslibpy, lazily).

The topic is advertised latched (a late subscriber still gets the transforms); the header stamp
is left out, so rosbridge fills it with its own clock (the machines' clocks may differ). A
latched publisher lives as long as the connection: :meth:`StaticTfPublisher.close` ends it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from exocal.errors import RobotLinkError
from exocal.geometry import conventions
from exocal.geometry.se3 import Array
from exocal.robot.connection import RosClient, RosConnection
from exocal.robot.tf_listener import TF_MESSAGE_TYPE, TF_STATIC_TOPIC


@dataclass(frozen=True)
class StaticTransform:
    parent: str
    child: str
    T_child_in_parent: Array  # (4, 4) [m]


def transform_msg(
    parent: str, child: str, T_child_in_parent: Array, stamp: dict[str, int] | None = None
) -> dict[str, Any]:
    """One ``geometry_msgs/TransformStamped`` as rosbridge JSON (T (4, 4) [m]); no ``stamp``: rosbridge fills it."""
    T = np.asarray(T_child_in_parent, dtype=np.float64)
    q = conventions.ros_quat_xyzw_from_R(T[:3, :3])
    header: dict[str, Any] = {"frame_id": parent} if stamp is None else {"stamp": stamp, "frame_id": parent}
    return {
        "header": header,
        "child_frame_id": child,
        "transform": {
            "translation": {"x": float(T[0, 3]), "y": float(T[1, 3]), "z": float(T[2, 3])},
            "rotation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])},
        },
    }


def tf_message(transforms: Sequence[StaticTransform]) -> dict[str, Any]:
    """A ``tf2_msgs/TFMessage`` as rosbridge JSON (no header stamp: rosbridge fills it)."""
    return {"transforms": [transform_msg(t.parent, t.child, t.T_child_in_parent) for t in transforms]}


class StaticTfPublisher(RosClient):
    """Connect, publish once (latched), keep the connection until :meth:`close`."""

    def __init__(self, host: str, port: int, topic: str = TF_STATIC_TOPIC, transport: str | None = "asyncio") -> None:
        self.host, self.port, self.topic_name, self.transport = host, port, topic, transport
        self._conn = RosConnection(host, port, transport)
        self._topic: Any = None

    def connect(self, timeout_s: float) -> None:
        self._conn.open(timeout_s, check_port=True)  # a refused port fails at once, naming host and port
        self._topic = self._conn.advertise(self.topic_name, TF_MESSAGE_TYPE, latch=True)

    def publish(self, transforms: Sequence[StaticTransform]) -> None:
        import roslibpy

        if self._topic is None or not self.is_connected:
            raise RobotLinkError(f"not connected to rosbridge at {self.url}: transforms not sent")
        self._topic.publish(roslibpy.Message(tf_message(transforms)))
