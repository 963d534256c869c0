"""Hand poses from the robot's TF tree over rosbridge (roslibpy, imported lazily).

:class:`TfPoseSource` subscribes to ``/tf`` and ``/tf_static`` (``tf2_msgs/TFMessage``) on its
own rosbridge connection, keeps the latest edges in a :class:`~exocal.geometry.tf_tree.TfTree`
and, at every ``/tf`` message, the pose of ``child`` in ``parent`` (the chain composed, with
its oldest header stamp). :meth:`TfPoseSource.pose_when_still` returns a pose only when

* the arm is still: over the last ``still_window_s`` of received poses the hand moved at most
  ``still_tol_m`` / ``still_tol_rad``;
* it is fresh: the latest ``/tf`` arrived within ``stale_s`` (else the stream is lost), and the
  chain's stamp (the robot's clock) is within ``stale_s`` of the frame's wall-clock time (a
  static-only chain never ages). This needs the robot's clock synchronised with this machine's
  (NTP / chrony, as ROS itself needs across machines).

Times: ``recv_s`` is ``time.monotonic()`` on this machine; stamps and frame times are Unix
seconds (``time.time()``).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

from exocal.errors import ExocalError, RobotLinkError
from exocal.geometry.se3 import Array
from exocal.geometry.tf_tree import (
    StampedTransform,
    TfLookup,
    TfTree,
    pose_spread,
    transform_from_xyz_quat_xyzw,
)
from exocal.robot.connection import RosClient, RosConnection

TF_MESSAGE_TYPE = "tf2_msgs/TFMessage"
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
HISTORY_S = 3.0  # keep this much pose history [s]


def stamp_seconds(stamp: dict[str, Any] | None) -> float | None:
    """Unix seconds of a ROS 1 (secs/nsecs) or ROS 2 (sec/nanosec) stamp; None when absent."""
    if not stamp:
        return None
    secs = stamp.get("secs", stamp.get("sec"))
    if secs is None:
        return None
    return float(secs) + 1e-9 * float(stamp.get("nsecs", stamp.get("nanosec", 0)))


def parse_tf_message(msg: dict[str, Any], static: bool) -> list[StampedTransform]:
    """The transforms of a ``tf2_msgs/TFMessage`` (static ones carry no stamp); ValueError names the bad field."""
    out = []
    for i, t in enumerate(msg.get("transforms") or []):
        try:
            header = t.get("header") or {}
            tr, rot = t["transform"]["translation"], t["transform"]["rotation"]
            T = transform_from_xyz_quat_xyzw([tr["x"], tr["y"], tr["z"]], [rot["x"], rot["y"], rot["z"], rot["w"]])
            stamp = None if static else stamp_seconds(header.get("stamp"))
            out.append(StampedTransform(str(header.get("frame_id", "")), str(t["child_frame_id"]), T, stamp))
        except (KeyError, TypeError, ExocalError) as exc:
            raise ValueError(f"TFMessage transforms[{i}]: expected header, child_frame_id, transform ({exc})") from None
    return out


@dataclass(frozen=True)
class TfSettings:
    """Which pose, and when it counts as still and fresh."""

    parent: str
    child: str
    stale_s: float = 0.5
    still_window_s: float = 0.2
    still_tol_m: float = 2e-4
    still_tol_rad: float = 3.5e-4  # 0.02 deg
    timeout_s: float = 10.0

    def check(self) -> None:
        for name, v in (("stale_s", self.stale_s), ("still_window_s", self.still_window_s)):
            if not v > 0:
                raise ExocalError(f"TF settings `{name}`: expected a positive number of seconds, got {v}")
        if not self.parent or not self.child:
            raise ExocalError(f"TF pose source: expected parent and child frames, got '{self.parent}', '{self.child}'")
        if not self.timeout_s > 0:
            raise ExocalError(f"TF settings `timeout_s`: expected a positive number of seconds, got {self.timeout_s}")


@dataclass(frozen=True)
class TfSample:
    recv_s: float  # time.monotonic() when the /tf message arrived
    pose: TfLookup


class TfPoseSource(RosClient):
    """``T_child_in_parent`` from TF; feed it messages with :meth:`on_tf` (tests) or :meth:`connect`."""

    def __init__(
        self,
        settings: TfSettings,
        host: str = "localhost",
        port: int = 9090,
        transport: str | None = "asyncio",
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        settings.check()
        self.s = settings
        self.host, self.port, self.transport = host, port, transport
        self._conn = RosConnection(host, port, transport)
        self.clock, self.sleep = clock, sleep
        self.tree = TfTree()
        self._history: deque[TfSample] = deque()
        self._last_recv: float | None = None
        self._error: str | None = None
        self._lock = threading.Lock()

    @property
    def where(self) -> str:
        return f"TF '{self.s.parent}' -> '{self.s.child}'"

    # --- messages ---------------------------------------------------------------------

    def on_tf(self, msg: dict[str, Any], static: bool = False) -> None:
        """Add a TFMessage's transforms; after a /tf message, sample the pose (if the chain is complete)."""
        now = self.clock()
        try:
            tfs = parse_tf_message(msg, static)
        except ValueError as exc:
            self._error = str(exc)
            return
        with self._lock:
            try:
                self.tree.set_all(tfs)
                pose = self.tree.lookup(self.s.parent, self.s.child)
            except ExocalError as exc:
                self._error = str(exc)
                return
            self._error = None
            if not static:
                self._last_recv = now
            self._history.append(TfSample(now, pose))
            while self._history and self._history[0].recv_s < now - HISTORY_S:
                self._history.popleft()

    def latest(self) -> TfSample | None:
        with self._lock:
            return self._history[-1] if self._history else None

    # --- the pose ---------------------------------------------------------------------

    def _check_alive(self, label: str) -> None:
        if self._conn.lost:
            raise RobotLinkError(f"{label}: lost the rosbridge connection at {self.url} ({self.where})")
        now = self.clock()
        if self._last_recv is None:
            why = f"; last problem: {self._error}" if self._error else ""
            raise RobotLinkError(f"{label}: no {self.where} from {TF_TOPIC}/{TF_STATIC_TOPIC} at {self.url}{why}")
        if now - self._last_recv > self.s.stale_s:
            raise RobotLinkError(
                f"{label}: {TF_TOPIC} is stale (last message {now - self._last_recv:.2f} s ago, "
                f"limit {self.s.stale_s:.2f} s)"
            )

    def still_pose(self, frame_wall_s: float) -> tuple[TfLookup | None, str]:
        """(pose, "") when still and fresh now, else (None, why not)."""
        now = self.clock()
        with self._lock:
            samples = list(self._history)
        recent = [h for h in samples if h.recv_s >= now - self.s.still_window_s]
        older = [h for h in samples if h.recv_s < now - self.s.still_window_s]
        if not recent or not older:
            return None, f"less than {self.s.still_window_s:.2f} s of poses"
        window = [older[-1], *recent]
        dt, dr = pose_spread([h.pose.T_child_in_parent for h in window])
        if dt > self.s.still_tol_m or dr > self.s.still_tol_rad:
            return None, f"the hand moved {dt * 1e3:.3f} mm / {dr * 57.29578:.4f} deg in {self.s.still_window_s:.2f} s"
        pose = recent[-1].pose
        if pose.stamp_s is not None and abs(pose.stamp_s - frame_wall_s) > self.s.stale_s:
            return None, (
                f"its stamp is {pose.stamp_s - frame_wall_s:+.3f} s from the frame (limit {self.s.stale_s:.2f} s; "
                "are the robot's and this machine's clocks synchronised?)"
            )
        return pose, ""

    def pose_when_still(self, frame_wall_s: float, label: str) -> TfLookup:
        """The pose once the hand is still and fresh for the frame grabbed at ``frame_wall_s`` [Unix s]."""
        t0 = self.clock()
        while True:
            self._check_alive(label)
            pose, why = self.still_pose(frame_wall_s)
            if pose is not None:
                return pose
            if self.clock() - t0 > self.s.timeout_s:
                raise RobotLinkError(f"{label}: no still, fresh {self.where} within {self.s.timeout_s:.1f} s: {why}")
            self.sleep(0.01)

    def wait_for_pose(self, timeout_s: float) -> TfLookup:
        """Block until the chain is complete (both frames known and connected)."""
        t0 = self.clock()
        while (sample := self.latest()) is None or self._last_recv is None:
            if self.clock() - t0 > timeout_s:
                why = f": {self._error}" if self._error else ""
                raise RobotLinkError(
                    f"no {self.where} from {TF_TOPIC}/{TF_STATIC_TOPIC} at {self.url} within {timeout_s:.1f} s{why} "
                    "(see `pose_source`)"
                )
            self.sleep(0.01)
        return sample.pose

    def T_hand_in_world(self, frame_wall_s: float, label: str) -> Array:
        """(4, 4) [m]: the still, fresh TF pose for a frame (the capture's hand pose source)."""
        return self.pose_when_still(frame_wall_s, label).T_child_in_parent

    # --- connection -------------------------------------------------------------------

    def connect(self, timeout_s: float) -> None:
        def failure(exc: str) -> str:
            return f"could not connect to rosbridge at {self.url} for TF within {timeout_s:.1f} s ({exc})"

        self._conn.open(timeout_s, failure)
        for name, static in ((TF_STATIC_TOPIC, True), (TF_TOPIC, False)):
            self._conn.subscribe(name, TF_MESSAGE_TYPE, partial(self.on_tf, static=static))
