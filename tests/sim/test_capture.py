"""write_sim_capture: capture.json / frames / ground_truth.json contracts; sensor noise."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from exocal.errors import ExocalError, OutputPathError
from exocal.geometry import kinematics, se3
from exocal.schema import CaptureManifest, GroundTruth, PoseList
from exocal.schema import json_io as io
from exocal.sim.camera import DEFAULT_CAMERA
from exocal.sim.capture import CAPTURE_SAMPLES, write_sim_capture
from exocal.sim.noise import NoiseDraws, add_sensor_noise
from exocal.sim.scene import RobotScene
from exocal.vision import detect

pytestmark = pytest.mark.slow

CAM = DEFAULT_CAMERA.scaled(0.25)
POSES = np.array(io.load_model(PoseList, "examples/panda_calib_poses.json").poses[:3])
CORNER_SAMPLES_TOL_PX = 0.01  # detected corners, capture renders without vs with multisampling (measured < 0.003)


def test_eye_to_hand_capture_folder(tmp_path):
    out = tmp_path / "cap"
    seen = []
    with RobotScene(camera=CAM) as scene:
        manifest, gt = write_sim_capture(out, scene, POSES, np.random.default_rng(0), progress=seen.append)
    assert seen == [0, 1, 2]
    m = io.load_model(CaptureManifest, out / "capture.json")
    assert m == manifest
    assert m.format == "exocal.capture/1" and m.mode == "eye_to_hand" and m.board == "even-larger-4x4"
    assert tuple(m.camera.image_size) == (480, 270) and m.camera.K is None
    assert m.robot is not None and m.robot.model == "panda"
    assert m.robot.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    arm = kinematics.panda()
    for i, f in enumerate(m.frames):
        assert f.image == f"frames/{i:03d}.png" and f.stamp is not None and f.stamp.endswith("Z")
        np.testing.assert_allclose(f.joint_positions, POSES[i])
        np.testing.assert_allclose(f.T_hand_in_world, arm.T_hand_in_world(POSES[i]), atol=1e-9)
        img = cv2.imread(str(out / f.image))
        assert img is not None and img.shape == (270, 480, 3)
    g = io.load_model(GroundTruth, out / "ground_truth.json")
    assert g == gt and g.mode == "eye_to_hand" and g.T_cam_in_hand is None
    np.testing.assert_allclose(g.T_cam_in_world, CAM.T_cam_in_world)
    np.testing.assert_allclose(g.T_board_in_hand, scene.T_board_in_hand)
    np.testing.assert_allclose(g.K, CAM.K)
    assert g.dist == [0.0] * 5 and g.board_scale == 1.0
    assert not list(out.rglob("*.tmp*"))  # atomic writes leave no temp files


def test_eye_in_hand_ground_truth_and_bad_poses(tmp_path):
    with RobotScene(camera=CAM, mode="eye_in_hand", board_scale=0.98) as scene:
        bad = POSES.copy()
        bad[1, 3] = 0.3  # joint 4 above its upper limit
        with pytest.raises(ExocalError, match="pose 1: panda_joint4"):
            write_sim_capture(tmp_path / "bad", scene, bad, np.random.default_rng(0))
        assert not (tmp_path / "bad").exists()  # nothing written for bad input
        with pytest.raises(ExocalError, match="expected 7 joints"):
            write_sim_capture(tmp_path / "bad", scene, POSES[:, :6], np.random.default_rng(0))
        _, gt = write_sim_capture(
            tmp_path / "eih", scene, POSES[:1], np.random.default_rng(0), sigma_dn=0, blur_sigma_px=0
        )
    assert gt.mode == "eye_in_hand" and gt.T_cam_in_world is None and gt.T_board_in_hand is None
    np.testing.assert_allclose(gt.T_cam_in_hand, scene.T_cam_in_hand)
    np.testing.assert_allclose(gt.T_board_in_world, scene.T_board_in_world)
    assert gt.board_scale == 0.98 and se3.is_rigid(np.array(gt.T_cam_in_hand))


def test_sensor_noise_statistics():
    flat = np.full((200, 300, 3), 120, dtype=np.uint8)
    noisy = add_sensor_noise(flat, np.random.default_rng(1), sigma_dn=2.0, blur_sigma_px=0.0)
    d = noisy.astype(float) - 120
    assert abs(d.mean()) < 0.05 and abs(d.std() - 2.0) < 0.1
    again = add_sensor_noise(flat, np.random.default_rng(1), sigma_dn=2.0, blur_sigma_px=0.0)
    np.testing.assert_array_equal(noisy, again)
    step = np.zeros((50, 50, 3), dtype=np.uint8)
    step[:, 25:] = 200
    blurred = add_sensor_noise(step, np.random.default_rng(1), sigma_dn=0.0, blur_sigma_px=1.0)
    assert 0 < blurred[10, 24, 0] < 100 < blurred[10, 25, 0] < 200  # the edge spreads, symmetric about 24.5
    assert abs(int(blurred[10, 24, 0]) + int(blurred[10, 25, 0]) - 200) <= 1
    np.testing.assert_array_equal(add_sensor_noise(step, np.random.default_rng(1), 0.0, 0.0), step)
    with pytest.raises(ValueError, match=">= 0"):
        add_sensor_noise(step, np.random.default_rng(1), sigma_dn=-1.0)


def test_sensor_noise_is_the_rounded_saturated_sum_of_a_normal_draw():
    """Pins the fast path to its definition: float32(image) + float32(rng.normal(0, sigma)), rounded half to
    even, clipped to 0..255; dark and bright pixels saturate instead of wrapping around."""
    rng = np.random.default_rng(4)
    img = rng.integers(0, 256, (90, 120, 3), dtype=np.uint8)
    img[:10], img[10:20] = 0, 255
    for sigma in (0.7, 2.0, 6.0):
        rng, ref_rng = np.random.default_rng(11), np.random.default_rng(11)
        got = add_sensor_noise(img, rng, sigma_dn=sigma, blur_sigma_px=0.0)
        ref_noise = ref_rng.normal(0.0, sigma, size=img.shape).astype(np.float32)
        want = np.clip(np.rint(img.astype(np.float32) + ref_noise), 0, 255).astype(np.uint8)
        assert got.dtype == np.uint8 and got.shape == img.shape
        np.testing.assert_array_equal(got, want)
        assert rng.random() == ref_rng.random()  # the generator is left where rng.normal leaves it (next frame)
    assert (got[:10] == 0).mean() > 0.4 and (got[10:20] == 255).mean() > 0.4  # about half saturate at 6 DN


def test_capture_frames_are_the_noised_renders_in_frame_order(tmp_path):
    """The writer thread noises frame i while frame i + 1 renders; it must draw from the generator in frame
    order, so a seed gives exactly the frames of rendering and noising one after the other."""
    with RobotScene(camera=CAM, offscreen_samples=CAPTURE_SAMPLES) as scene:
        write_sim_capture(tmp_path / "cap", scene, POSES, np.random.default_rng(7))
        rng = np.random.default_rng(7)
        want = [add_sensor_noise(scene.render(q), rng) for q in POSES]
    for i, w in enumerate(want):
        frame = tmp_path / "cap" / f"frames/{i:03d}.png"
        np.testing.assert_array_equal(cv2.imread(str(frame)), w)
        assert frame.stat().st_size >= w.nbytes  # stored uncompressed (FRAME_PNG_PARAMS): fast to write and read


def test_noise_drawn_before_the_capture_gives_the_same_frames(tmp_path):
    """`solve --sim` starts the noise draws before its scene is built: the frames are the ones of a seed."""
    shape = (CAM.image_size[1], CAM.image_size[0], 3)
    with RobotScene(camera=CAM, offscreen_samples=CAPTURE_SAMPLES) as scene:
        write_sim_capture(tmp_path / "a", scene, POSES, np.random.default_rng(7))
        rng = np.random.default_rng(7)
        with NoiseDraws(rng, shape, 2.0, len(POSES), ahead=2) as noise:
            write_sim_capture(tmp_path / "b", scene, POSES, rng, noise=noise)
        for bad in (NoiseDraws(rng, (8, 8, 3), 2.0, 1), NoiseDraws(rng, shape, 1.0, 1)):
            with bad, pytest.raises(ValueError, match="noise: drawn at sigma_dn"):
                write_sim_capture(tmp_path / "c", scene, POSES, rng, noise=bad)
    assert not (tmp_path / "c").exists()  # refused before anything was written
    for i in range(len(POSES)):
        a, b = (cv2.imread(str(tmp_path / d / f"frames/{i:03d}.png")) for d in "ab")
        np.testing.assert_array_equal(a, b)


def test_a_frame_that_cannot_be_written_is_an_error(tmp_path):
    out = tmp_path / "cap"
    out.mkdir()
    (out / "frames").write_text("a file where the frames folder goes")
    with (
        RobotScene(camera=CAM, offscreen_samples=CAPTURE_SAMPLES) as scene,
        pytest.raises(OutputPathError, match=r"frames/000\.png: cannot write"),
    ):
        write_sim_capture(out, scene, POSES, np.random.default_rng(0))
    assert not (out / "capture.json").exists()


def test_capture_renders_without_multisampling_keep_the_board_corners():
    """CAPTURE_SAMPLES = 0: the print is a texture filtered once per pixel either way, so the detected
    corners agree with the multisampled render; only geometric outlines (a few % of the pixels) differ."""
    cam = DEFAULT_CAMERA.scaled(0.5)
    with RobotScene(camera=cam) as smooth, RobotScene(camera=cam, offscreen_samples=CAPTURE_SAMPLES) as fast:
        for q in POSES:
            a, b = smooth.render(q), fast.render(q)
            assert 0 < np.mean(np.any(a != b, axis=2)) < 0.03
            oa, _ = detect.detect_board(a, smooth.board)
            ob, _ = detect.detect_board(b, fast.board)
            assert oa.n_corners == ob.n_corners >= 48
            np.testing.assert_array_equal(oa.object_points_m, ob.object_points_m)
            assert np.abs(oa.image_points_px - ob.image_points_px).max() < CORNER_SAMPLES_TOL_PX
    with pytest.raises(ExocalError, match="offscreen_samples must be one of"):
        RobotScene(camera=cam, offscreen_samples=3)
