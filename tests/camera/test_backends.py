"""Camera backends: spec parsing, opencv (file + buffered device), realsense without SDK, folder import."""

import json
import time

import cv2
import numpy as np
import pytest

from exocal.camera import CAMERA_SPECS, open_camera
from exocal.camera import opencv_camera as ocam
from exocal.errors import CameraError, InputFileError

Q = [0.0, -0.5, 0.0, -2.2, 0.0, 1.9, 0.8]


def test_unknown_spec_lists_valid_forms():
    with pytest.raises(CameraError) as e:
        open_camera("usb:0")
    for form in ("opencv:<index|path|url>", "realsense[:serial]", "folder:<dir>", "sim[:scale]"):
        assert form in str(e.value)
    assert len(CAMERA_SPECS) == 4
    with pytest.raises(CameraError, match="unknown camera 'opencv'"):
        open_camera("opencv")


def test_realsense_without_sdk_says_how_to_install():
    try:
        import pyrealsense2  # noqa: F401

        pytest.skip("pyrealsense2 is installed here")
    except ImportError:
        pass
    with pytest.raises(CameraError, match=r"pip install 'exocal\[realsense\]'"):
        open_camera("realsense:123456")


def test_sim_needs_the_simulated_robot():
    with pytest.raises(CameraError, match="with `sim`"):
        open_camera("sim")


def test_opencv_video_file_frames_in_order(tmp_path):
    path = tmp_path / "clip.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 10, (64, 48))
    for i in range(4):
        w.write(np.full((48, 64, 3), 40 * i, np.uint8))
    w.release()
    cam = open_camera(f"opencv:{path}")
    try:
        assert cam.image_size == (64, 48)
        means = [cam.grab().mean() for _ in range(4)]
        assert np.all(np.diff(means) > 30)  # each grab is the next frame, none skipped
        with pytest.raises(CameraError, match="no frame"):
            cam.grab()
    finally:
        cam.close()


def test_opencv_missing_source():
    with pytest.raises(CameraError, match="could not open"):
        open_camera("opencv:/nonexistent/clip.avi")


class QueuedStream:
    """A stand-in for a stream (or a driver) that queues every frame until it is read: frame k is sent at
    ``t0 + k * period`` and shows k; a read returns the oldest frame not read yet, waiting if none was sent."""

    def __init__(self, *_args, period_s: float = 0.02):
        self.t0, self.period_s, self.k, self.released = time.monotonic(), period_s, 0, False

    def isOpened(self):
        return True

    def sent_at(self, k: int) -> float:
        return self.t0 + k * self.period_s

    def read(self):
        self.k += 1
        time.sleep(max(0.0, self.sent_at(self.k) - time.monotonic()))
        return True, np.full((8, 8, 3), self.k % 256, np.uint8)

    def release(self):
        self.released = True


def fake_devices(monkeypatch, device_class) -> list:
    """cv2.VideoCapture replaced by ``device_class``; the devices opened, in order."""
    devices: list = []

    def open_device(*args):
        devices.append(device_class(*args))
        return devices[-1]

    monkeypatch.setattr(cv2, "VideoCapture", open_device)
    return devices


def test_opencv_live_source_gives_a_frame_sent_after_the_call_not_a_queued_one(monkeypatch):
    """Seconds of queued frames (the arm moved meanwhile) are never handed out: the frame returned was sent after
    the call, FLUSH_FRAMES frames on."""
    devices = fake_devices(monkeypatch, QueuedStream)
    cam = ocam.OpenCVCamera("http://127.0.0.1:1/x.mjpg")
    try:
        for _ in range(3):
            time.sleep(0.2)  # the arm moves: 10 frames sent meanwhile
            called = time.monotonic()
            frame = cam.grab()
            k = next(k for k in range(devices[0].k, -1, -1) if k % 256 == int(frame[0, 0, 0]))
            assert devices[0].sent_at(k) >= called  # sent after the call
    finally:
        cam.close()
    assert devices[0].released and not cam._reader.is_alive()  # type: ignore[union-attr]


def test_opencv_grab_waits_for_flush_frames_new_frames(monkeypatch):
    fake_devices(monkeypatch, QueuedStream)
    cam = ocam.OpenCVCamera("http://127.0.0.1:1/x.mjpg", flush_frames=8)
    try:
        time.sleep(0.1)
        before = cam._count
        frame = cam.grab()
        assert cam._count - before >= 8 and int(frame[0, 0, 0]) == (cam._count + 1) % 256  # the 8th new one on
    finally:
        cam.close()


def test_opencv_open_passes_stream_timeouts_to_urls_only(monkeypatch):
    """V4L2 (a device by index) takes no open parameters: given any, OpenCV fails the open."""
    calls: list[tuple] = []

    def open_device(*args):
        calls.append(args)
        return QueuedStream(*args)

    monkeypatch.setattr(cv2, "VideoCapture", open_device)
    for source in ("0", "http://127.0.0.1:1/x.mjpg"):
        ocam.OpenCVCamera(source).close()
    ms = 5000
    assert calls == [
        (0,),
        (
            "http://127.0.0.1:1/x.mjpg",
            cv2.CAP_ANY,
            [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms],
        ),
    ]


class BlockingStream(QueuedStream):
    """A device whose reads after the first block for 2 s (V4L2 waits up to 10 s for a frame that does not come)."""

    reading = False

    def read(self):
        if self.k:
            self.reading = True
            time.sleep(2.0)
            self.reading = False
        return super().read()

    def release(self):
        assert not self.reading, "released under a read"
        super().release()


def test_opencv_close_never_releases_under_a_blocked_read(monkeypatch):
    devices = fake_devices(monkeypatch, BlockingStream)
    cam = ocam.OpenCVCamera("http://127.0.0.1:1/x.mjpg", timeout_s=0.1)
    time.sleep(0.2)  # the reader is inside a 2 s read now
    cam.close()  # gives up after 1.1 s, leaving the release to the reader
    assert not devices[0].released and cam._reader is not None
    cam._reader.join(3.0)
    assert devices[0].released and not cam._reader.is_alive()


class SilentStream(QueuedStream):
    """Delivers its first frame, then nothing."""

    def read(self):
        if self.k:
            time.sleep(0.01)
            return False, None
        return super().read()


def test_opencv_stream_that_stops_is_one_error_within_the_timeout(monkeypatch):
    monkeypatch.setattr(cv2, "VideoCapture", SilentStream)
    cam = ocam.OpenCVCamera("http://127.0.0.1:1/x.mjpg", timeout_s=0.3)
    t0 = time.monotonic()
    with pytest.raises(CameraError, match=r"no frame for 0.3 s \(device stopped delivering\)"):
        cam.grab()
    assert time.monotonic() - t0 < 2.0
    cam.close()


def make_folder(tmp_path, joints_json, n_images=3):
    d = tmp_path / "shots"
    d.mkdir()
    for k in reversed(range(n_images)):  # written out of order: the camera sorts by name
        cv2.imwrite(str(d / f"{k:02d}.png"), np.full((30, 40, 3), 50 * k, np.uint8))
    (d / "joints.json").write_text(json.dumps(joints_json))
    return d


def test_folder_list_of_lists_sorted(tmp_path):
    joints = [[0.1 * k, *Q[1:]] for k in range(3)]
    cam = open_camera(f"folder:{make_folder(tmp_path, joints)}")
    assert cam.image_size == (40, 30)
    for k in range(3):
        img = cam.grab()
        assert int(img[0, 0, 0]) == 50 * k
        assert np.allclose(cam.last_joints_rad, joints[k])
    with pytest.raises(CameraError, match="all 3 images were used"):
        cam.grab()


def test_folder_pose_list_format(tmp_path):
    body = {"format": "exocal.poses/1", "robot": "fr3", "joint_names": [f"fr3_joint{i}" for i in range(1, 8)]}
    cam = open_camera(f"folder:{make_folder(tmp_path, {**body, 'poses': [Q, Q]}, n_images=2)}")
    assert cam.robot == "fr3" and len(cam) == 2


def test_folder_pose_list_is_put_in_the_models_joint_order(tmp_path):
    """A joints.json pose list with joints 1 and 3 swapped (names and values alike) records the true joints."""
    from exocal.geometry import kinematics

    order = [2, 1, 0, 3, 4, 5, 6]
    names = [f"panda_joint{k + 1}" for k in order]
    body = {"format": "exocal.poses/1", "robot": "panda", "joint_names": names, "poses": [[Q[k] for k in order]] * 2}
    cam = open_camera(f"folder:{make_folder(tmp_path, body, n_images=2)}")
    cam.in_model_order(kinematics.panda())
    cam.grab()
    np.testing.assert_array_equal(cam.last_joints_rad, Q)
    bad = tmp_path / "bad"
    bad.mkdir()
    body["joint_names"] = [f"j{k}" for k in range(7)]
    cam = open_camera(f"folder:{make_folder(bad, body, n_images=2)}")
    with pytest.raises(InputFileError, match=r"joints.json: joint_names .* do not name the joints of panda"):
        cam.in_model_order(kinematics.panda())


@pytest.mark.parametrize(
    ("joints", "message"),
    [
        ([Q, Q], "has 2 joint vectors but the folder has 3 images"),
        ({"poses": [Q]}, "not a valid PoseList"),
        ([[0.0, "a"]], "expected a JSON list of joint vectors"),
    ],
)
def test_folder_bad_joints_file(tmp_path, joints, message):
    with pytest.raises(InputFileError, match=message):
        open_camera(f"folder:{make_folder(tmp_path, joints)}")


def test_folder_without_joints_file(tmp_path):
    d = make_folder(tmp_path, [Q] * 3)
    (d / "joints.json").unlink()
    with pytest.raises(CameraError, match=r"missing .*joints\.json"):
        open_camera(f"folder:{d}")


def test_only_urls_and_devices_are_live_sources():
    assert ocam._is_device("/dev/null")  # a character device, as /dev/video0
    assert not ocam._is_device(__file__) and not ocam._is_device("seq/img_%03d.png")
    assert ocam._is_device("/dev/video9")  # not plugged in: still named a device, opened as one
