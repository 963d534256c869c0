"""A simulated robot behind a loopback rosbridge-protocol server (``websockets``).

It speaks the part of the rosbridge v2 JSON protocol exocal uses (``advertise``,
``unadvertise``, ``publish``, ``subscribe``, ``unsubscribe``; ``status`` and anything
else is ignored) on 127.0.0.1. Commands on ``command_topic`` go to the simulated Franka/GELLO
follower (exocal.robot.sim_follower: position[0:7] in order, stale stamps dropped, a first-order
lag). The measured state is published as ``sensor_msgs/JointState`` at ``state_rate_hz`` (>= 100 Hz)
with the model's joint names, and the arm's TF tree (exocal.robot.sim_tf) on ``/tf`` at the same rate
and on ``/tf_static`` (at subscribe and once a second). It also hosts a FollowJointTrajectory
controller on ``action`` (exocal.robot.sim_fjt). Runs on its own asyncio loop in a background thread.

Other topics are relayed as rosbridge does: a ``publish`` goes to every subscriber of its topic,
and the last message of a topic advertised ``latch: true`` is sent to later subscribers while its
publisher stays connected (``/tf_static`` from ``exocal publish``). ``time_scale`` > 1 runs the
simulated follower that many times faster than real time (a quick rehearsal;
:func:`exocal.robot.sim_follower.rehearsal_settings` compresses the driver's timing to match).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import RobotLinkError
from exocal.geometry import kinematics
from exocal.geometry.se3 import Array
from exocal.robot.config import DEFAULT_COMMAND_TOPIC, DEFAULT_STATE_TOPIC
from exocal.robot.fjt_client import DEFAULT_ACTION
from exocal.robot.sim_fjt import SimTrajectoryServer
from exocal.robot.sim_follower import READY_Q_RAD, ReceivedCommand, SimFollower, joint_state_message, received_command
from exocal.robot.sim_tf import moving_edges, static_edges, tf_message
from exocal.robot.tf_listener import TF_STATIC_TOPIC, TF_TOPIC


class SimBridge:
    """Start with :meth:`start` (returns the port), stop with :meth:`stop`; thread-safe accessors."""

    def __init__(
        self,
        model: kinematics.RobotModel | None = None,
        q0_rad: ArrayLike | None = None,
        tau_s: float = 0.05,
        state_rate_hz: float = 125.0,
        state_topic: str = DEFAULT_STATE_TOPIC,
        command_topic: str = DEFAULT_COMMAND_TOPIC,
        action: str = DEFAULT_ACTION,
        time_scale: float = 1.0,
    ) -> None:
        self.model: kinematics.RobotModel = model if model is not None else kinematics.panda()
        self.n = len(self.model.joint_names)
        q0 = np.asarray(READY_Q_RAD if q0_rad is None else q0_rad, dtype=np.float64).reshape(-1)
        kinematics.check_joint_limits(self.model, q0, "simulated robot start")
        if state_rate_hz < 100:
            raise ValueError(f"state_rate_hz: expected >= 100 Hz, got {state_rate_hz}")
        self.follower = SimFollower(q0, tau_s, time_scale, time.monotonic())  # the joints (under _lock)
        self.state_rate_hz = float(state_rate_hz)
        self.state_topic = state_topic
        self.command_topic = command_topic
        self.port = 0
        self.publish_state = True  # False: stop publishing state (stale-state tests)
        self.publish_tf = True  # False: no TF of the arm on /tf or /tf_static (stale-TF and relay tests)
        self._t_static = 0.0
        self._tasks: set[asyncio.Future[None]] = set()
        self.fjt = SimTrajectoryServer(tuple(self.model.joint_names), action)  # FollowJointTrajectory goals
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._stop_evt: asyncio.Event | None = None
        self._subs: dict[Any, set[str]] = {}  # connection -> subscribed topics
        self._latching: dict[Any, set[str]] = {}  # connection -> topics it advertised latched
        self._latched: dict[str, tuple[Any, dict[str, Any]]] = {}  # topic -> (publisher, last message)
        self.published: list[tuple[str, dict[str, Any]]] = []  # (topic, msg) of every relayed publish
        self._error: BaseException | None = None

    # --- accessors -------------------------------------------------------------------

    def measured_q(self) -> Array:
        """(n,) [rad] current simulated joints."""
        with self._lock:
            return self.follower.q_rad.copy()

    def received(self) -> list[ReceivedCommand]:
        with self._lock:
            return list(self.follower.commands)

    @property
    def n_connections(self) -> int:
        return len(self._subs)

    # --- lifecycle -------------------------------------------------------------------

    def start(self, timeout_s: float = 5.0) -> int:
        self._thread = threading.Thread(target=self._run, name="exocal-sim-bridge", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s) or self._error is not None:
            raise RobotLinkError(f"the simulated robot bridge did not start: {self._error or 'timeout'}")
        return self.port

    def stop(self) -> None:
        loop = self._loop
        if loop is not None and self._stop_evt is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._stop_evt.set)
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def __enter__(self) -> SimBridge:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def drop_connections(self) -> None:
        """Close every client connection now (simulates a lost link); the server keeps listening."""
        loop = self._loop
        if loop is None:
            return
        fut = asyncio.run_coroutine_threadsafe(self._close_all(), loop)
        fut.result(timeout=5.0)

    # --- server ----------------------------------------------------------------------

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:
            self._error = exc
            self._ready.set()

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self._loop = asyncio.get_running_loop()
        self._stop_evt = asyncio.Event()
        async with serve(self._handle, "127.0.0.1", 0, compression=None) as server:
            self.port = int(next(iter(server.sockets)).getsockname()[1])
            ticker = asyncio.create_task(self._tick())
            self._ready.set()
            await self._stop_evt.wait()
            ticker.cancel()
            await self._close_all()

    async def _close_all(self) -> None:
        conns = list(self._subs)
        self._subs.clear()
        for ws in conns:
            with contextlib.suppress(Exception):
                await ws.close()

    async def _handle(self, ws: Any) -> None:
        self._subs[ws] = set()
        try:
            async for raw in ws:
                try:
                    msg = json.loads(raw)
                except (ValueError, TypeError):
                    continue
                self._on_message(ws, msg)
        except Exception:
            pass
        finally:
            self._subs.pop(ws, None)
            with self._lock:
                self.fjt.drop(ws, time.monotonic())
            self._latching.pop(ws, None)
            for topic in [t for t, (pub, _m) in self._latched.items() if pub is ws]:
                del self._latched[topic]  # a latched message lives as long as its publisher

    def _on_message(self, ws: Any, msg: dict[str, Any]) -> None:
        op, topic = msg.get("op"), msg.get("topic")
        subs = self._subs.get(ws)
        if subs is None:  # connection already dropped by drop_connections
            return
        if op == "subscribe" and isinstance(topic, str):
            subs.add(topic)
            if topic == TF_STATIC_TOPIC and self.publish_tf:  # latched: a new subscriber gets the tree at once
                self._spawn(self._send_static_tf(ws))
            if topic in self._latched:
                self._send(ws, topic, self._latched[topic][1])
        elif op == "unsubscribe" and isinstance(topic, str):
            subs.discard(topic)
        elif op == "advertise" and isinstance(topic, str) and msg.get("latch"):
            self._latching.setdefault(ws, set()).add(topic)
        elif op == "unadvertise" and isinstance(topic, str):
            self._latching.get(ws, set()).discard(topic)
            if self._latched.get(topic, (None,))[0] is ws:
                del self._latched[topic]
        elif op == "publish" and topic == self.command_topic:
            self._on_command(msg.get("msg") or {})
        elif self.fjt.handles(msg):
            with self._lock:
                now = time.monotonic()
                self.follower.advance(now)
                self._send_later(self.fjt.on_message(ws, msg, now))
        elif op == "publish" and isinstance(topic, str):
            self._relay(ws, topic, msg.get("msg") or {}, bool(msg.get("latch")))
        # status / anything else: nothing to do

    def _relay(self, ws: Any, topic: str, body: dict[str, Any], latch: bool) -> None:
        with self._lock:
            self.published.append((topic, body))
        if latch or topic in self._latching.get(ws, set()):
            self._latched[topic] = (ws, body)
        for other, topics in list(self._subs.items()):
            if topic in topics:
                self._send(other, topic, body)

    def _send(self, ws: Any, topic: str, body: dict[str, Any]) -> None:
        """Queue one message to ``ws`` (called on the server's loop)."""
        self._send_later([(ws, json.dumps({"op": "publish", "topic": topic, "msg": body}))])

    def _on_command(self, body: dict[str, Any]) -> None:
        command = received_command(body, self.n, time.monotonic(), time.time())
        with self._lock:
            self.follower.apply(command)

    def _spawn(self, coro: Any) -> None:
        task = asyncio.ensure_future(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def _send_later(self, replies: list[tuple[Any, str]]) -> None:
        async def send(ws: Any, text: str) -> None:
            with contextlib.suppress(Exception):
                await ws.send(text)

        for ws, text in replies:
            self._spawn(send(ws, text))

    async def _send_static_tf(self, ws: Any) -> None:
        text = json.dumps({"op": "publish", "topic": TF_STATIC_TOPIC, "msg": tf_message(static_edges(self.model))})
        with contextlib.suppress(Exception):
            await ws.send(text)

    async def _publish_tf(self, q: Array, wall_s: float, now_s: float) -> None:
        """/tf from the joints (stamped with the wall clock); /tf_static again once a second."""
        text = json.dumps({"op": "publish", "topic": TF_TOPIC, "msg": tf_message(moving_edges(self.model, q, wall_s))})
        resend_static = now_s - self._t_static >= 1.0
        if resend_static:
            self._t_static = now_s
        for ws, topics in list(self._subs.items()):
            if TF_TOPIC in topics:
                with contextlib.suppress(Exception):
                    await ws.send(text)
            if resend_static and TF_STATIC_TOPIC in topics:
                await self._send_static_tf(ws)

    async def _tick(self) -> None:
        period = 1.0 / self.state_rate_hz
        with self._lock:
            self.follower.t_last_s = time.monotonic()
        names = list(self.model.joint_names)
        while True:
            now = time.monotonic()
            with self._lock:
                self.follower.advance(now)
                q = self.follower.q_rad.copy()
                q_traj = self.fjt.target(now)  # past the last point's time: exactly the last point
                if q_traj is not None:  # a running FollowJointTrajectory goal drives the follower
                    self.follower.target_rad = q_traj
                self._send_later(self.fjt.step(now))  # then the goal may end (the target stays)
            if self.publish_tf:
                await self._publish_tf(q, time.time(), now)
            if self.publish_state:
                state = joint_state_message(names, q, time.time())
                text = json.dumps({"op": "publish", "topic": self.state_topic, "msg": state})
                for ws, topics in list(self._subs.items()):
                    if self.state_topic in topics:
                        with contextlib.suppress(Exception):
                            await ws.send(text)
            await asyncio.sleep(max(0.0, period - (time.monotonic() - now)))


__all__ = ["SimBridge"]
