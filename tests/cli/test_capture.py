"""`exocal capture --sim --camera sim`: a valid, crash-safe, resumable capture folder."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from exocal.camera import sim_camera
from exocal.cli.app import app
from exocal.errors import CameraError
from exocal.geometry import kinematics
from exocal.schema import CaptureManifest, GroundTruth
from exocal.schema import json_io as io

runner = CliRunner()
MODEL = kinematics.panda()
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "panda_calib_poses.json"
FAST = ["--max-velocity", "10.0", "--duration", "0.05", "--sim-lag", "0.005", "--settle-tol", "0.002"]
SETTLE_TOL = 0.002  # [rad], as passed above
FK_TOL = 1e-9  # T_hand_in_world vs FK of the recorded joints
#: the simulated arm 4x faster than real time (--time-scale: shorter moves and stillness window, the same
#: settle tolerance) where a test checks the folder, not the timing; the valid-folder and manual captures
#: keep real time
REHEARSAL = ["--time-scale", "4"]


def example_poses(n):
    if EXAMPLE.is_file():
        return json.loads(EXAMPLE.read_text())["poses"][:n]
    base = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.9, 0.8])
    return [(base + 0.15 * k * np.array([1, 0.5, -1, 0.3, 1, -0.5, 1])).tolist() for k in range(n)]


def write_poses(tmp_path, n):
    p = tmp_path / "poses.json"
    body = {"format": "exocal.poses/1", "robot": "panda", "joint_names": list(MODEL.joint_names)}
    p.write_text(json.dumps({**body, "poses": example_poses(n)}))
    return p


def capture(out, poses, *extra):
    args = ["capture", "--out", str(out), "--poses", str(poses), "--camera", "sim:0.5", "--sim", "--auto"]
    return runner.invoke(app, [*args, *FAST, *extra])


def check_folder(out, poses_path):
    m = io.load_model(CaptureManifest, out / "capture.json")
    targets = json.loads(Path(poses_path).read_text())["poses"]
    assert m.format == "exocal.capture/1" and m.mode == "eye_to_hand" and m.board == "even-larger-4x4"
    assert m.camera.K is not None and tuple(m.camera.image_size) == (960, 540)
    assert m.robot is not None and m.robot.joint_names == list(MODEL.joint_names)
    for f in m.frames:
        i = int(Path(f.image).stem)
        img = cv2.imread(str(out / f.image))
        assert img is not None and img.shape == (540, 960, 3)
        q = np.asarray(f.joint_positions)
        assert np.max(np.abs(q - targets[i])) <= SETTLE_TOL  # measured at the settled pose
        assert np.allclose(f.T_hand_in_world, MODEL.T_hand_in_world(q), atol=FK_TOL)
        assert f.stamp and f.stamp.endswith("Z")
    return m


@pytest.mark.slow
def test_capture_writes_a_valid_folder(tmp_path):
    poses = write_poses(tmp_path, 3)
    out = tmp_path / "cap"
    r = capture(out, poses)
    assert r.exit_code == 0, r.output
    m = check_folder(out, poses)
    assert [f.image for f in m.frames] == ["frames/000.png", "frames/001.png", "frames/002.png"]
    assert "captured frames/002.png" in r.output
    text = " ".join(r.output.split())
    assert "pose 1/3, ETA" in text and "pose 3/3, all done" in text  # progress with an ETA at every pose
    assert sorted(p.name for p in (out / "frames").iterdir()) == ["000.png", "001.png", "002.png"]  # no temp left
    gt = io.load_model(GroundTruth, out / "ground_truth.json")  # the simulator's truth beside the capture
    assert gt.mode == "eye_to_hand" and gt.T_cam_in_world is not None
    # an existing capture is never overwritten without --resume
    before = (out / "capture.json").read_bytes()
    r2 = capture(out, poses)
    assert r2.exit_code == 1
    assert "already holds a capture" in r2.output and "--resume" in r2.output
    assert (out / "capture.json").read_bytes() == before


@pytest.mark.slow
def test_interrupted_capture_resumes_without_loss_or_duplicates(tmp_path, monkeypatch):
    poses = write_poses(tmp_path, 4)
    out = tmp_path / "cap"
    orig = sim_camera.SceneCamera.grab
    calls = {"n": 0}

    def failing_grab(self):
        calls["n"] += 1
        if calls["n"] == 3:
            raise CameraError("camera 'sim': unplugged (test)")
        return orig(self)

    monkeypatch.setattr(sim_camera.SceneCamera, "grab", failing_grab)
    r = capture(out, poses, *REHEARSAL)
    assert r.exit_code == 1 and "unplugged" in r.output
    assert f"kept: 2 frames in {out / 'capture.json'}; the same command with --resume" in " ".join(r.output.split())
    m = io.load_model(CaptureManifest, out / "capture.json")
    assert [f.image for f in m.frames] == ["frames/000.png", "frames/001.png"]
    kept = {name: (out / "frames" / name).read_bytes() for name in ("000.png", "001.png")}

    monkeypatch.setattr(sim_camera.SceneCamera, "grab", orig)
    r = capture(out, poses, "--resume", *REHEARSAL)
    assert r.exit_code == 0, r.output
    assert "2 poses already captured, 2 to go" in r.output
    m = check_folder(out, poses)
    assert [f.image for f in m.frames] == [f"frames/{i:03d}.png" for i in range(4)]
    for name, data in kept.items():
        assert (out / "frames" / name).read_bytes() == data


def test_folder_import(tmp_path):
    src = tmp_path / "shots"
    src.mkdir()
    rng = np.random.default_rng(0)
    joints = example_poses(2)
    for k in range(2):
        cv2.imwrite(str(src / f"img_{k}.png"), rng.integers(0, 255, (120, 160, 3), dtype=np.uint8))
    (src / "joints.json").write_text(json.dumps(joints))
    out = tmp_path / "cap"
    r = runner.invoke(app, ["capture", "--out", str(out), "--camera", f"folder:{src}"])
    assert r.exit_code == 0, r.output
    assert "board not detected" in r.output  # noise images: the miss is reported
    m = io.load_model(CaptureManifest, out / "capture.json")
    assert len(m.frames) == 2 and m.camera.K is None
    for f, q in zip(m.frames, joints, strict=True):
        assert np.allclose(f.joint_positions, q)
        assert np.allclose(f.T_hand_in_world, MODEL.T_hand_in_world(q), atol=FK_TOL)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--camera", "webcam"], "unknown camera 'webcam': expected one of opencv:"),
        (["--camera", "sim"], "--camera sim renders the simulated robot: add --sim"),
        (["--camera", "opencv:0", "--mode", "sideways"], "--mode: expected eye_to_hand or eye_in_hand"),
        (["--camera", "opencv:0", "--board", "nope"], "unknown board 'nope'"),
        (["--camera", "opencv:0"], "--poses POSES.json is required"),
    ],
)
def test_bad_input_writes_nothing(tmp_path, args, message):
    out = tmp_path / "cap"
    r = runner.invoke(app, ["capture", "--out", str(out), *args])
    assert r.exit_code == 1
    assert message in r.output
    assert not out.exists()


def test_bad_pose_writes_nothing(tmp_path):
    p = tmp_path / "poses.json"
    body = {"format": "exocal.poses/1", "robot": "panda", "joint_names": list(MODEL.joint_names)}
    p.write_text(json.dumps({**body, "poses": [[0.0, 0.0, 0.0, -1.0, 0.0, 5.0, 0.0]]}))
    out = tmp_path / "cap"
    r = runner.invoke(app, ["capture", "--out", str(out), "--poses", str(p), "--camera", "sim", "--sim", "--auto"])
    assert r.exit_code == 1
    assert "pose 0: panda_joint6 = 5.0000 rad is outside" in r.output
    assert not out.exists()


def test_out_under_a_file_is_refused_before_the_arm_moves(tmp_path, monkeypatch):
    from exocal.cli.commands import drive_poses

    def no_link(*_a, **_k):
        raise AssertionError("the robot link was opened although --out was unusable")

    monkeypatch.setattr(drive_poses, "open_link", no_link)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    out = blocker / "cap"
    r = runner.invoke(app, ["capture", "--out", str(out), "--poses", str(write_poses(tmp_path, 2)), "--camera", "sim",
                            "--sim", "--auto"])  # fmt: skip
    assert r.exit_code == 1 and f"--out {out}: cannot create the folder {out}: {blocker} is a file" in r.output
    assert blocker.read_text() == "x"


SIM_CAM_POS_TOL_MM = 1.0  # solve on a clean half-resolution sim capture: measured ~0.09 mm
SIM_CAM_ROT_TOL_DEG = 0.1  # measured ~0.006 deg


@pytest.mark.slow
def test_capture_solves_to_sim_accuracy(tmp_path):
    poses = write_poses(tmp_path, 8)
    cap, sol = tmp_path / "cap", tmp_path / "sol"
    fast = ["--max-velocity", "10", "--duration", "0.05", "--sim-lag", "0.005", "--settle-tol", "0.001"]
    fast += REHEARSAL
    args = ["capture", "--out", str(cap), "--poses", str(poses), "--camera", "sim:0.5", "--sim", "--auto", *fast]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert (cap / "ground_truth.json").is_file()
    r = runner.invoke(app, ["solve", str(cap), "--out", str(sol)])
    assert r.exit_code == 0, r.output
    res = json.loads((sol / "calibration.json").read_text())
    assert res["n_poses_used"] == 8
    assert res["T_cam_world_pos_err_mm"] <= SIM_CAM_POS_TOL_MM
    assert res["T_cam_world_rot_err_deg"] <= SIM_CAM_ROT_TOL_DEG


@pytest.mark.slow
def test_manual_capture_sends_no_command(tmp_path, monkeypatch):
    from exocal.robot import sim_bridge
    from exocal.robot.sim_follower import READY_Q_RAD

    bridges = []
    orig = sim_bridge.SimBridge.start

    def start(self, timeout_s=5.0):
        bridges.append(self)
        return orig(self, timeout_s)

    monkeypatch.setattr(sim_bridge.SimBridge, "start", start)
    out = tmp_path / "cap"
    args = ["capture", "--out", str(out), "--manual", "--camera", "sim:0.5", "--sim", "--settle-tol", "0.002"]
    r = runner.invoke(app, args, input="\n\nq\n")
    assert r.exit_code == 0, r.output
    m = io.load_model(CaptureManifest, out / "capture.json")
    assert [f.image for f in m.frames] == ["frames/000.png", "frames/001.png"]
    for f in m.frames:
        assert np.allclose(f.joint_positions, READY_Q_RAD, atol=1e-9)  # the arm was not moved
    assert bridges[0].received() == []  # read-only link: nothing was ever published


@pytest.mark.slow
def test_capture_serves_the_preview_of_each_captured_frame(tmp_path, monkeypatch):
    from exocal.cli.preview_server import PreviewState

    published = []
    original = PreviewState.publish

    def record(self, annotated, coverage, stats):
        published.append(stats)
        original(self, annotated, coverage, stats)

    monkeypatch.setattr(PreviewState, "publish", record)
    poses = write_poses(tmp_path, 2)
    out = tmp_path / "cap"
    r = capture(out, poses, "--preview-port", "0", *REHEARSAL)
    assert r.exit_code == 0, r.output
    assert "preview of the captured frames at http://127.0.0.1:" in r.output
    check_folder(out, poses)
    assert len(published) >= 2 and published[-1]["stats"]["n_markers"] > 0
    assert published[-1]["intrinsics"] == "known"


def _resumable_capture(tmp_path, poses_path):
    """A capture folder with pose 0 of ``poses_path`` recorded (as an interrupted run leaves it)."""
    out = tmp_path / "cap"
    (out / "frames").mkdir(parents=True)
    q = json.loads(Path(poses_path).read_text())["poses"][0]
    cv2.imwrite(str(out / "frames" / "000.png"), np.zeros((540, 960, 3), np.uint8))
    m = {"format": "exocal.capture/1", "mode": "eye_to_hand", "board": "even-larger-4x4",
         "camera": {"name": "sim", "image_size": [960, 540]},
         "frames": [{"image": "frames/000.png", "T_hand_in_world": MODEL.T_hand_in_world(q).tolist(),
                     "joint_positions": q}]}  # fmt: skip
    (out / "capture.json").write_text(json.dumps(m))
    return out


def test_resume_with_another_pose_list_is_refused_before_anything_opens(tmp_path, monkeypatch):
    from exocal.cli.commands import drive_poses

    monkeypatch.setattr(drive_poses, "open_link", lambda *a, **k: pytest.fail("the link was opened"))
    out = _resumable_capture(tmp_path, write_poses(tmp_path, 3))
    other = tmp_path / "other.json"
    body = json.loads((tmp_path / "poses.json").read_text())
    other.write_text(json.dumps({**body, "poses": [[q[0] + 0.2, *q[1:]] for q in body["poses"]]}))
    before = (out / "capture.json").read_bytes()
    r = capture(out, other, "--resume")
    msg = " ".join(r.output.split())
    assert r.exit_code == 1 and "frames/000.png was taken 0.200 rad (panda_joint1) away from pose 0 of" in msg
    assert (out / "capture.json").read_bytes() == before


def test_a_capture_stopped_by_ctrl_c_says_what_it_kept(tmp_path, monkeypatch):
    from exocal.cli.commands import drive_poses

    def interrupted(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(drive_poses, "open_link", interrupted)
    out = _resumable_capture(tmp_path, write_poses(tmp_path, 3))
    r = capture(out, tmp_path / "poses.json", "--resume")
    assert r.exit_code != 0
    assert f"kept: 1 frame in {out / 'capture.json'}; the same command with --resume" in " ".join(r.output.split())
