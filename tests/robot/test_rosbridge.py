"""RosbridgeLink over a REAL roslibpy client against the loopback bridge: state errors, a refused port,
and the command stream under CPU load and a stalled network thread (issue 16: no catch-up bursts)."""

import os
import threading
import time
import warnings

import numpy as np
import pytest
from command_stream import max_window_speed
from sim_arm import MODEL, Q_START, connect, link_config, wait_received

from exocal.errors import RobotLinkError
from exocal.robot.config import LinkConfig
from exocal.robot.driver import DriveSettings, PoseDriver
from exocal.robot.rosbridge import RosbridgeLink


def test_no_state_on_topic_is_a_clear_error(sim):
    link = connect(sim, state_topic="/wrong/joint_states")
    try:
        with pytest.raises(RobotLinkError, match=r"no measured joint state on /wrong/joint_states .* within 0.3 s"):
            link.wait_for_state(0.3)
    finally:
        link.close()


def test_wrong_joint_names_are_reported(sim):
    cfg = LinkConfig(joint_names=tuple(f"fr3_joint{i}" for i in range(1, 8)), host="127.0.0.1", port=sim.port)
    link = RosbridgeLink(cfg)
    link.connect(5.0)
    try:
        t0 = time.monotonic()
        with pytest.raises(
            RobotLinkError, match=r"does not fit: \d+ messages refused over \d+\.\d s, the last: .*lack fr3_joint1"
        ):
            link.wait_for_state(20.0)
        assert time.monotonic() - t0 < 10.0  # said as the refused messages come, not after the 20 s timeout
    finally:
        link.close()


def closed_local_port():
    """A local TCP port nobody listens on (bound, then released)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_refused_connection_fails_at_once_naming_host_and_port():
    port = closed_local_port()
    link = RosbridgeLink(link_config(port))
    t0 = time.monotonic()
    with pytest.raises(RobotLinkError, match=rf"connection refused by 127\.0\.0\.1:{port}"):
        link.connect(30.0)
    # "at once": far below the 30 s timeout it was given (a generous bound, not a speed target)
    assert time.monotonic() - t0 < 10.0
    assert not link.is_connected


# --- the command stream under real CPU load (issue 16: no catch-up bursts) ---------------------------

LOAD_VMAX = 0.4  # [rad/s], the limit of the measurement
LOAD_WINDOW_S = 0.1
LOAD_MOVE_RAD = 0.3  # joint 1: a 1.4 s segment at 0.4 rad/s
LOAD_BOUND_S = 20.0  # every load process and thread ends by itself after this long
#: The receiver stamps arrivals in Python: its own scheduling delay can bunch arrivals that left the
#: sender dt apart. This slack (the receiver being late by up to 10 ms inside a 0.1 s window) is allowed
#: on top of the limit; a catch-up burst after a 50 ms stall of the sender exceeds it five times over.
RECV_SLACK_S = 0.01
RECEIVER = """
import json, sys
from exocal.robot.sim_bridge import SimBridge
bridge = SimBridge(q0_rad=json.loads(sys.argv[1]), tau_s=0.01)
print(bridge.start(), flush=True)
sys.stdin.readline()
print(json.dumps([[c.recv_s, c.positions_rad.tolist()] for c in bridge.received()]), flush=True)
bridge.stop()
"""
BUSY = f"import time\nt = time.monotonic() + {LOAD_BOUND_S}\nwhile time.monotonic() < t:\n    pass\n"


@pytest.mark.slow
def test_command_speed_stays_within_the_limit_under_real_cpu_load():
    """A busy thread (holding the GIL) and a busy process starve the sender while it drives a separate
    receiver process; the receiver's arrival stamps must stay within the limit over every 0.1 s window."""
    import json
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    recv = subprocess.Popen(
        [sys.executable, "-c", RECEIVER, json.dumps(Q_START.tolist())],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    busy = subprocess.Popen([sys.executable, "-c", BUSY])
    stop = threading.Event()

    def hog() -> None:
        t_end = time.monotonic() + LOAD_BOUND_S
        while not stop.is_set() and time.monotonic() < t_end:
            sum(range(1000))

    switch = sys.getswitchinterval()
    link = None
    try:
        port = int(recv.stdout.readline())
        cfg = LinkConfig(joint_names=MODEL.joint_names, host="127.0.0.1", port=port)
        link = RosbridgeLink(cfg)
        link.connect(10.0)
        link.wait_for_state(10.0)
        settings = DriveSettings(
            max_velocity_rad_s=LOAD_VMAX, min_duration_s=0.1, rate_hz=100.0, settle_timeout_s=10.0, state_timeout_s=10.0
        )
        drv = PoseDriver(link, MODEL, settings)
        sent: list[tuple[float, list[float]]] = []  # what the driver commanded, stamped as it hands it over
        send = link.send_positions

        def record(q_rad: object) -> None:
            sent.append((time.monotonic(), np.asarray(q_rad, dtype=np.float64).tolist()))
            send(q_rad)

        link.send_positions = record  # type: ignore[method-assign]
        sys.setswitchinterval(0.02)  # the hog keeps the GIL for up to 20 ms at a time: the sender falls behind
        hogger = threading.Thread(target=hog, daemon=True)
        hogger.start()
        try:
            drv.move_to(0, Q_START + np.array([LOAD_MOVE_RAD, 0, 0, 0, 0, 0, 0]))
            finished = True
        except RobotLinkError as exc:  # so starved that the state went stale: the driver stopped, as it must
            assert "stale" in str(exc), exc
            finished = False
    finally:
        stop.set()
        sys.setswitchinterval(switch)
        busy.kill()
        busy.wait(timeout=10)
        if link is not None:
            link.close()
        out, _ = recv.communicate("\n", timeout=30)
    received = json.loads(out.strip().splitlines()[-1])
    times = [t for t, _ in received]
    q = [p for _, p in received]
    n_segment = LOAD_MOVE_RAD * 1.875 / LOAD_VMAX * 100
    assert len(received) >= (n_segment if finished else 30)  # the segment (or 0.3 s of it) arrived
    # The driver's commands, as it hands them over under the load: within the limit over every 0.1 s window
    # (this is what the driver's schedule guarantees; the old driver's catch-up bursts broke it).
    commanded = max_window_speed([t for t, _ in sent], [p for _, p in sent], LOAD_WINDOW_S)
    assert commanded <= LOAD_VMAX * (1 + 1e-6), commanded
    # At the receiver the stream could arrive bunched when roslibpy's network thread (in this GIL-starved
    # process) stalled with frames queued (0.71 rad/s in one CI run on a loaded 2-core machine): a send now
    # returns once its frame is in the socket, so frames leave >= dt apart (asserted with an injected stall
    # in test_a_stalled_network_thread_does_not_bunch_the_commands). The receiver's own process can still
    # stamp arrivals late and together under this load: measured, and reported when above the limit.
    received_speed = max_window_speed(times, q, LOAD_WINDOW_S)
    if received_speed > LOAD_VMAX * (LOAD_WINDOW_S + RECV_SLACK_S) / LOAD_WINDOW_S:
        warnings.warn(f"receiver saw {received_speed:.3f} rad/s over a 0.1 s window (transport bunching)", stacklevel=1)


STALL_S = 0.06  # roslibpy's network thread stops this long (6 samples at 100 Hz) ...
STALL_EVERY_S = 0.2  # ... this often, while the driver streams a segment


@pytest.mark.slow
def test_a_stalled_network_thread_does_not_bunch_the_commands(sim):
    """roslibpy's event-loop thread (which writes the frames to the socket) is stopped for 60 ms every
    0.2 s during a move: a sender that only queued its frames would see them leave back to back after
    each stall (a catch-up burst at the receiver). The link returns from a send once the frame is in the
    socket, so the driver's schedule shifts instead: the receiver's view stays within the limit."""
    link = connect(sim)
    ros = link._conn.ros
    stop = threading.Event()

    def stall() -> None:
        while not stop.wait(STALL_EVERY_S):
            ros.call_later(0, lambda: time.sleep(STALL_S))  # runs ON the network thread: it stops there

    staller = threading.Thread(target=stall, daemon=True)
    try:
        settings = DriveSettings(max_velocity_rad_s=LOAD_VMAX, min_duration_s=0.1, rate_hz=100.0)
        drv = PoseDriver(link, MODEL, settings)
        drv.wait_first_state()
        staller.start()
        drv.move_to(0, Q_START + np.array([LOAD_MOVE_RAD, 0, 0, 0, 0, 0, 0]))
    finally:
        stop.set()
        staller.join(5.0)
        link.close()
    rec = wait_received(sim, drv.n_commands)
    assert len(rec) == drv.n_commands and len(rec) >= LOAD_MOVE_RAD * 1.875 / LOAD_VMAX * 100
    speed = max_window_speed([c.recv_s for c in rec], [c.positions_rad for c in rec], LOAD_WINDOW_S)
    assert speed <= LOAD_VMAX * (LOAD_WINDOW_S + RECV_SLACK_S) / LOAD_WINDOW_S, speed


def test_a_few_refused_states_before_good_ones_are_waited_through():
    """Another driver's message first (a gripper's joints on /joint_states), then the arm's: the wait takes it."""
    import threading

    names = [f"panda_joint{i}" for i in range(1, 8)]
    link = RosbridgeLink(LinkConfig(joint_names=tuple(names), host="127.0.0.1", port=1))
    for _ in range(10):
        link._on_state({"name": ["panda_finger_joint1"], "position": [0.04]})

    def arm_starts():
        time.sleep(2.5)  # longer than REFUSED_SPAN_S after the burst: a burst is no span of refusals
        link._on_state({"name": names, "position": [0.1] * 7})

    threading.Thread(target=arm_starts, daemon=True).start()
    st = link.wait_for_state(5.0)
    assert st.positions_rad.tolist() == [0.1] * 7
