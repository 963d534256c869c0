"""`exocal drive-poses --sim`: the whole command over the simulated robot and real roslibpy."""

import json
import threading
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.geometry import kinematics
from exocal.robot import sim_bridge
from exocal.robot.sim_bridge import SimBridge
from exocal.robot.sim_follower import READY_Q_RAD

runner = CliRunner()
MODEL = kinematics.panda()
POSES = [
    [0.10, -0.60, 0.00, -2.30, 0.00, 1.70, 0.70],
    [0.30, -0.50, 0.10, -2.20, 0.10, 1.80, 0.90],
    [-0.10, -0.70, 0.00, -2.40, -0.10, 1.60, 0.60],
]
FAST = ["--max-velocity", "2.0", "--duration", "0.1", "--sim-lag", "0.01", "--settle-tol", "0.005"]
STEP_TOL = 1e-9  # [rad]


def write_poses(tmp_path, poses=POSES, name="poses.json"):
    p = tmp_path / name
    p.write_text(
        json.dumps(
            {"format": "exocal.poses/1", "robot": "panda", "joint_names": list(MODEL.joint_names), "poses": poses}
        )
    )
    return p


def record_bridges(monkeypatch, drop_after_s=None):
    """Keep every SimBridge the command starts (and optionally drop its connections after a delay)."""
    started: list[SimBridge] = []
    orig = SimBridge.start

    def start(self, timeout_s=5.0):
        port = orig(self, timeout_s)
        started.append(self)
        if drop_after_s is not None:
            self.drop_timer = threading.Timer(drop_after_s, self.drop_connections)
            self.drop_timer.start()
        return port

    monkeypatch.setattr(sim_bridge.SimBridge, "start", start)
    return started


@pytest.mark.slow
def test_auto_runs_all_poses_within_the_speed_limit(tmp_path, monkeypatch):
    bridges = record_bridges(monkeypatch)
    r = runner.invoke(app, ["drive-poses", str(write_poses(tmp_path)), "--sim", "--auto", *FAST])
    assert r.exit_code == 0, r.output
    for i in range(3):
        assert f"pose {i}: reached" in r.output
    assert "done: 3 moves" in r.output
    cmds = np.stack([c.positions_rad for c in bridges[0].received()])
    assert np.max(np.abs(cmds[0] - np.array(READY_Q_RAD))) <= 1e-6  # started from the measured joints
    assert np.abs(np.diff(cmds, axis=0)).max() <= 2.0 / 100.0 + STEP_TOL
    assert np.allclose(cmds[-1], POSES[-1], atol=1e-12)


@pytest.mark.slow
def test_interactive_back_and_quit(tmp_path, monkeypatch):
    bridges = record_bridges(monkeypatch)
    r = runner.invoke(app, ["drive-poses", str(write_poses(tmp_path)), "--sim", *FAST], input="\n\nb\nq\n")
    assert r.exit_code == 0, r.output
    reached = [line.split(":")[0] for line in r.output.splitlines() if "reached" in line]
    assert reached == ["pose 0", "pose 1", "pose 0"]
    assert "quit: 3 moves" in r.output
    rec = bridges[0].received()
    assert np.allclose(rec[-1].positions_rad, POSES[0], atol=1e-12)  # last command: back at pose 0, then silence


def test_no_keys_on_stdin_is_an_error_naming_auto_not_a_quiet_quit(tmp_path, monkeypatch):
    record_bridges(monkeypatch)
    r = runner.invoke(app, ["drive-poses", str(write_poses(tmp_path)), "--sim", *FAST], input="")  # as </dev/null
    msg = " ".join(r.output.split())
    assert r.exit_code == 1 and "error: the input ended at a prompt (stdin is not a terminal" in msg
    assert "or pass --auto to run every pose without asking" in msg and "reached" not in msg


@pytest.mark.slow
def test_disconnect_mid_segment_exits_non_zero_naming_the_pose(tmp_path, monkeypatch):
    bridges = record_bridges(monkeypatch, drop_after_s=0.6)
    slow = ["--max-velocity", "0.3", "--duration", "2.0", "--sim-lag", "0.01"]
    r = runner.invoke(app, ["drive-poses", str(write_poses(tmp_path)), "--sim", "--auto", *slow])
    assert r.exit_code == 1
    assert "pose 0: lost the robot connection" in r.output
    sim = bridges[0]
    sim.drop_timer.join(5.0)
    n = len(sim.received())
    assert 0 < n < 200  # dropped mid-segment (>= 2 s = 200 samples)
    time.sleep(1.5)  # longer than roslibpy's reconnect delay: no queued command may be replayed
    assert len(sim.received()) == n


def test_out_of_limit_pose_is_refused_before_connecting(tmp_path, monkeypatch):
    bridges = record_bridges(monkeypatch)
    bad = [POSES[0], [0.0, 0.0, 0.0, 0.3, 0.0, 1.0, 0.0]]
    r = runner.invoke(app, ["drive-poses", str(write_poses(tmp_path, bad)), "--sim", "--auto"])
    assert r.exit_code == 1
    assert "pose 1: panda_joint4 = 0.3000 rad is outside its limits" in r.output
    assert bridges == []  # nothing was started, connected or moved


def test_wrong_joint_count_is_refused(tmp_path, monkeypatch):
    bridges = record_bridges(monkeypatch)
    r = runner.invoke(app, ["drive-poses", str(write_poses(tmp_path, [[0.0] * 6])), "--sim", "--auto"])
    assert r.exit_code == 1
    assert "pose 0: expected 7 joints" in r.output
    assert bridges == []


def test_the_pose_list_is_driven_by_its_joint_names(tmp_path):
    """A list whose joint_names run in another order goes to the joints they name; one naming other joints is
    refused before anything connects."""
    from exocal.cli.commands.drive_poses import load_poses

    order = [2, 1, 0, 3, 4, 5, 6]
    names = [MODEL.joint_names[k] for k in order]
    p = tmp_path / "permuted.json"
    p.write_text(json.dumps({"format": "exocal.poses/1", "robot": "panda", "joint_names": names,
                             "poses": [[q[k] for k in order] for q in POSES]}))  # fmt: skip
    _, poses = load_poses(p, None)
    np.testing.assert_array_equal(poses, POSES)
    p.write_text(json.dumps({"format": "exocal.poses/1", "robot": "panda", "joint_names": [f"j{k}" for k in range(7)],
                             "poses": POSES}))  # fmt: skip
    r = runner.invoke(app, ["drive-poses", str(p), "--auto", "--port", "1"])
    assert r.exit_code == 1 and "do not name the joints of panda: expected panda_joint1" in r.output.replace("\n", " ")


def test_no_bridge_is_a_clear_error(tmp_path):
    probe = SimBridge()
    port = probe.start()
    probe.stop()
    r = runner.invoke(
        app,
        [
            "drive-poses",
            str(write_poses(tmp_path)),
            "--auto",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--timeout",
            "30",  # a refused port must fail at once, not after the timeout
        ],
    )
    assert r.exit_code == 1
    assert f"could not connect to rosbridge at ws://127.0.0.1:{port}" in r.output
    assert f"connection refused by 127.0.0.1:{port}" in r.output
    assert "(see --host, --port)" in r.output  # the core names parameters; the command, its flags


def test_time_scale_rehearsal_prints_progress_and_eta(tmp_path):
    r = runner.invoke(app, ["drive-poses", str(write_poses(tmp_path)), "--sim", "--auto", "--time-scale", "4", *FAST])
    assert r.exit_code == 0, r.output
    text = " ".join(r.output.split())
    assert "4x real time" in text
    assert "pose 1/3, ETA" in text and "pose 2/3, ETA" in text and "at real speed" in text
    assert "pose 3/3, all done" in text and "done: 3 moves" in text


def test_time_scale_needs_sim(tmp_path):
    r = runner.invoke(app, ["drive-poses", str(write_poses(tmp_path)), "--auto", "--time-scale", "4"])
    assert r.exit_code == 1 and "--time-scale 4 applies to the simulated robot only: add --sim" in r.output


def test_pose_progress_eta_is_the_mean_time_per_pose_times_the_poses_left():
    from types import SimpleNamespace

    from exocal.cli.commands.drive_poses import PoseProgress

    now = [100.0]
    prog = PoseProgress(5, clock=lambda: now[0])  # rich markup in the line: [bold]...[/]
    rep = SimpleNamespace(index=7, error_rad=0.001, worst_joint="panda_joint1", segment_s=1.0, settle_s=0.1)
    now[0] = 130.0  # two poses in 30 s: 15 s each, 3 left -> 45 s
    prog.line(SimpleNamespace(**{**vars(rep), "index": 6}))
    assert "pose 2/5[/], ETA 0m45s" in prog.line(rep)
    now[0] = 145.0  # back to pose 7 (b): still 2 poses reached, 3 moves in 45 s, 3 left -> 45 s
    assert "pose 2/5[/], ETA 0m45s" in prog.line(rep)
    done = PoseProgress(2, clock=lambda: now[0])
    done.line(rep)
    assert "pose 1/2[/], ETA" in done.line(rep)  # the same pose twice is not "all done"


def test_a_real_arm_is_never_asked_for_more_than_2_rad_s(tmp_path):
    r = runner.invoke(app, ["drive-poses", str(write_poses(tmp_path)), "--auto", "--max-velocity", "50", "--port", "1"])
    msg = " ".join(r.output.split())
    assert r.exit_code == 1 and "--max-velocity: expected at most 2 rad/s for a real arm" in msg and "got 50.0" in msg


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--max-velocity", "0"], "--max-velocity: expected a positive speed in rad/s, got 0.0"),
        (["--robot", "ur5"], "expected one of panda, fr3 (or any MJCF: --robot-xml with its --hand-link)"),
        (["--rate", "10"], "--rate: expected a command rate of 50-250 Hz (rosbridge carries no more), got 10.0"),
        (["--rate", "1000000"], "--rate: expected a command rate of 50-250 Hz"),
        (["--settle-timeout", "0"], "--settle-timeout: expected a positive number, got 0.0"),
        (["--joint-names", "a,b"], "--joint-names: expected 'panda', 'fr3' or a comma list of 7 distinct names"),
    ],
)
def test_bad_settings_name_the_flag(tmp_path, monkeypatch, args, message):
    bridges = record_bridges(monkeypatch)
    r = runner.invoke(app, ["drive-poses", str(write_poses(tmp_path)), "--sim", "--auto", *args])
    assert r.exit_code == 1 and message in " ".join(r.output.split()), r.output
    assert bridges == []
