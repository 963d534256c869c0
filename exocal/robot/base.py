"""The RobotLink Protocol (what the pose driver needs of a robot) and an in-memory fake.

All times are ``time.monotonic()`` seconds on this machine (``stamp_s`` is when the
state was *received*, never the sender's clock). Joint vectors are (n,) [rad] in the
robot model's joint order.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import RobotLinkError
from exocal.geometry.se3 import Array

#: Default: a state older than this [s] is stale (the Franka follower also drops commands older than 0.5 s).
DEFAULT_STALE_S = 0.5


@dataclass(frozen=True)
class JointState:
    """A measured joint state: ``positions_rad`` (n,) [rad] in model order; ``stamp_s`` receive time [s, monotonic]."""

    positions_rad: Array
    stamp_s: float


class RobotLink(Protocol):
    """A connection to one arm: measured joints in, joint position commands out."""

    stale_s: float

    @property
    def is_connected(self) -> bool: ...

    def connect(self, timeout_s: float) -> None:
        """Open the connection; RobotLinkError after ``timeout_s``."""
        ...

    def wait_for_state(self, timeout_s: float) -> JointState:
        """Block until a measured state arrives; RobotLinkError after ``timeout_s``."""
        ...

    def latest_state(self) -> JointState | None:
        """The most recent measured state (None before the first one)."""
        ...

    def send_positions(self, q_rad: ArrayLike) -> None:
        """Command (n,) joint positions [rad]; RobotLinkError when not connected (never queued)."""
        ...

    def close(self) -> None: ...


def fresh_state(link: RobotLink, where: str, now_s: float | None = None) -> JointState:
    """The latest state, or RobotLinkError when the link is lost or the state is stale."""
    if not link.is_connected:
        raise RobotLinkError(f"lost the robot connection {where}; stopped publishing")
    st = link.latest_state()
    now = time.monotonic() if now_s is None else now_s
    if st is None:
        raise RobotLinkError(f"no measured joint state {where}; stopped publishing")
    age = now - st.stamp_s
    if age > link.stale_s:
        raise RobotLinkError(
            f"measured joint state is stale {where} (last one {age:.2f} s ago, limit {link.stale_s:.2f} s); "
            "stopped publishing"
        )
    return st


def lag_toward(q_rad: Array, target_rad: Array, dt_s: float, tau_s: float) -> Array:
    """(n,) [rad] joints ``dt_s`` [s] later, following ``target_rad`` with a first-order lag of ``tau_s`` [s]
    (``tau_s`` <= 0: there at once). The simulated followers' dynamics."""
    a = 1.0 - math.exp(-dt_s / tau_s) if tau_s > 0 else 1.0
    return q_rad + a * (target_rad - q_rad)


@dataclass
class FakeRobotLink:
    """In-memory RobotLink for unit tests: the measured joints follow commands with a first-order lag.

    ``fail_after_commands``: the link drops after that many commands (the next send raises).
    ``freeze_state_after_commands``: the state stops updating after that many commands (goes stale).
    """

    q0_rad: ArrayLike
    tau_s: float = 0.02
    stale_s: float = DEFAULT_STALE_S
    fail_after_commands: int | None = None
    freeze_state_after_commands: int | None = None
    clock: Callable[[], float] = time.monotonic
    commands: list[tuple[float, Array]] = field(default_factory=list)  # (send time [s], (n,) [rad])
    _q: Array = field(init=False)
    _target: Array = field(init=False)
    _t: float = field(init=False, default=0.0)
    _connected: bool = field(init=False, default=False)
    _lock: threading.Lock = field(init=False, default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self._q = np.asarray(self.q0_rad, dtype=np.float64).reshape(-1).copy()
        self._target = self._q.copy()

    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self, timeout_s: float) -> None:
        self._connected = True
        self._t = self.clock()

    def _advance(self) -> None:
        now = self.clock()
        frozen = self.freeze_state_after_commands is not None and len(self.commands) >= self.freeze_state_after_commands
        if not frozen:
            self._q = lag_toward(self._q, self._target, max(0.0, now - self._t), self.tau_s)
            self._t = now

    def latest_state(self) -> JointState | None:
        if not self._connected:
            return None
        with self._lock:
            self._advance()
            return JointState(self._q.copy(), self._t)

    def wait_for_state(self, timeout_s: float) -> JointState:
        st = self.latest_state()
        if st is None:
            raise RobotLinkError(f"no joint state within {timeout_s:.1f} s: the fake link is not connected")
        return st

    def send_positions(self, q_rad: ArrayLike) -> None:
        if self.fail_after_commands is not None and len(self.commands) >= self.fail_after_commands:
            self._connected = False
        if not self._connected:
            raise RobotLinkError("lost the robot connection: command not sent")
        q = np.asarray(q_rad, dtype=np.float64).reshape(-1)
        if q.shape != self._q.shape:
            raise RobotLinkError(f"command has {q.size} joints, the robot has {self._q.size}")
        with self._lock:
            self._advance()
            self._target = q.copy()
            self.commands.append((self.clock(), q.copy()))

    def push_to(self, q_rad: ArrayLike) -> None:
        """Someone moved the arm by hand to (n,) ``q_rad`` [rad]: it is measured there and holds still."""
        q = np.asarray(q_rad, dtype=np.float64).reshape(-1)
        if q.shape != self._q.shape:
            raise RobotLinkError(f"pushed to {q.size} joints, the robot has {self._q.size}")
        with self._lock:
            self._q, self._target = q.copy(), q.copy()

    def close(self) -> None:
        self._connected = False
