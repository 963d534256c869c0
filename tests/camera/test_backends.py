"""Camera backends: spec parsing, opencv (file + buffered device), realsense without SDK, folder import."""

import json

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


class BufferedDevice:
    """A stand-in for a USB camera driver that buffers frames: frame k shows the value k."""

    def __init__(self, _target):
        self.k = 0

    def isOpened(self):
        return True

    def grab(self):
        self.k += 1
        return True

    def read(self):
        self.k += 1
        return True, np.full((8, 8, 3), self.k, np.uint8)

    def release(self):
        pass


def test_opencv_device_flushes_buffered_frames(monkeypatch):
    devices: list[BufferedDevice] = []

    def open_device(*args):
        devices.append(BufferedDevice(*args))
        return devices[-1]

    monkeypatch.setattr(cv2, "VideoCapture", open_device)
    cam = ocam.OpenCVCamera("0")
    before = devices[0].k
    frame = cam.grab()
    # the returned frame comes after FLUSH_FRAMES discarded ones: never one buffered before the call
    assert int(frame[0, 0, 0]) == before + ocam.FLUSH_FRAMES + 1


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
