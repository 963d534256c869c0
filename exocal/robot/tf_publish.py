"""Static transforms to a robot over rosbridge: ``tf2_msgs/TFMessage`` on ``/tf_static`` (roslibpy, lazily).

The topic is advertised latched (a late subscriber still gets the transforms); the header stamp
is left out, so rosbridge fills it with its own clock (the machines' clocks may differ). A
latched publisher lives as long as the connection: :meth:`StaticTfPublisher.close` ends it.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from exocal.errors import RobotLinkError
from exocal.geometry import conventions
from exocal.geometry.se3 import Array

TF_STATIC_TOPIC = "/tf_static"
TF_MESSAGE_TYPE = "tf2_msgs/TFMessage"


@dataclass(frozen=True)
class StaticTransform:
    parent: str
    child: str
    T_child_in_parent: Array  # (4, 4) [m]


def tf_message(transforms: Sequence[StaticTransform]) -> dict[str, Any]:
    """A ``tf2_msgs/TFMessage`` as rosbridge JSON (no header stamp: rosbridge fills it)."""
    out = []
    for t in transforms:
        T = np.asarray(t.T_child_in_parent, dtype=np.float64)
        q = conventions.ros_quat_xyzw_from_R(T[:3, :3])
        out.append(
            {
                "header": {"frame_id": t.parent},
                "child_frame_id": t.child,
                "transform": {
                    "translation": {"x": float(T[0, 3]), "y": float(T[1, 3]), "z": float(T[2, 3])},
                    "rotation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])},
                },
            }
        )
    return {"transforms": out}


class StaticTfPublisher:
    """Connect, publish once (latched), keep the connection until :meth:`close`."""

    def __init__(self, host: str, port: int, topic: str = TF_STATIC_TOPIC, transport: str | None = "asyncio") -> None:
        self.host, self.port, self.topic_name, self.transport = host, port, topic, transport
        self._ros: Any = None
        self._topic: Any = None

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def connect(self, timeout_s: float) -> None:
        import roslibpy

        from exocal.robot.rosbridge import make_ros, probe, stop_reconnecting

        t0 = time.monotonic()
        probe(self.host, self.port, timeout_s)  # a refused port fails at once, naming host and port
        try:
            self._ros = make_ros(self.host, self.port, self.transport)
            self._ros.run(timeout=max(0.1, timeout_s - (time.monotonic() - t0)))
        except (roslibpy.core.RosTimeoutError, OSError) as exc:
            if self._ros is not None:
                stop_reconnecting(self._ros)
            self._ros = None
            raise RobotLinkError(
                f"could not connect to rosbridge at {self.url} within {timeout_s:.1f} s ({exc}); "
                "is rosbridge_server running there? (see `host`, `port`, `timeout_s`)"
            ) from None
        self._topic = roslibpy.Topic(self._ros, self.topic_name, TF_MESSAGE_TYPE, latch=True, reconnect_on_close=False)
        self._topic.advertise()

    @property
    def is_connected(self) -> bool:
        return self._ros is not None and bool(self._ros.is_connected)

    def publish(self, transforms: Sequence[StaticTransform]) -> None:
        import roslibpy

        if self._topic is None or not self.is_connected:
            raise RobotLinkError(f"not connected to rosbridge at {self.url}: transforms not sent")
        self._topic.publish(roslibpy.Message(tf_message(transforms)))

    def close(self) -> None:
        from exocal.robot.rosbridge import stop_reconnecting

        ros, self._ros = self._ros, None
        if ros is None:
            return
        stop_reconnecting(ros)
        with contextlib.suppress(Exception):  # closing a dead socket must not hide the real error
            if ros.is_connected and self._topic is not None:
                self._topic.unadvertise()
            ros.close(timeout=2.0)
