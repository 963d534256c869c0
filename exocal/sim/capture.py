"""Simulated capture folders (docs/formats.md) with their ground truth, and pose lists."""

from __future__ import annotations

import contextlib
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import cast

import cv2
import numpy as np

from exocal import boards
from exocal.errors import ExocalError, InputFileError
from exocal.geometry import kinematics
from exocal.schema import BoardSpec, CameraInfo, CaptureManifest, FrameRecord, GroundTruth, PoseList, RobotInfo
from exocal.schema import json_io as io
from exocal.sim.noise import NoiseDraws, apply_sensor_noise, check_levels
from exocal.sim.scene import RobotScene

#: ``RobotScene(offscreen_samples=...)`` of simulated captures: no multisampling. The board's print is a
#: texture, sampled once per pixel with or without it, so its detected corners move by < 0.003 px
#: (0.0004 px RMS, 20 frames of `exocal solve --sim`) against 0.03 px of sensor-noise RMS; only robot and
#: board outlines (~0.5 % of the pixels) lose their smoothing, which the sensor blur softens; the render
#: takes half the time.
CAPTURE_SAMPLES = 0
#: Frames rendered ahead of the one being noised and written (each holds a (H, W, 3) image).
_FRAMES_IN_FLIGHT = 2
#: ``cv2.imwrite`` parameters of the frames: stored (zlib level 0), unfiltered PNG. Lossless like any PNG;
#: a noisy 1080p frame is 6.2 MB instead of OpenCV's default 3.0 MB (noise barely compresses), but takes
#: 10 instead of 62 ms CPU to write and 6 instead of 41 ms to read (docs/benchmarks.md).
FRAME_PNG_PARAMS = (cv2.IMWRITE_PNG_COMPRESSION, 0, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE)


def load_pose_list(path: Path | str, robot: kinematics.RobotModel | None = None) -> PoseList:
    """Load a pose list; checks its robot, joint names, joint count and limits (against ``robot`` when
    given, e.g. a scene built from an MJCF, else the list's named robot model)."""
    poses = io.load_model(PoseList, path)
    # DHArm is a frozen dataclass (read-only fields): structurally a RobotModel for reading
    model = robot if robot is not None else cast(kinematics.RobotModel, kinematics.get_robot_model(poses.robot))
    if robot is None or len(poses.joint_names) == len(model.joint_names):  # the values in the model's order, by name
        try:
            ordered = kinematics.in_model_order(poses.poses, poses.joint_names, model)
        except ExocalError as exc:
            raise InputFileError(path, str(exc)) from None
        poses = poses.model_copy(update={"poses": ordered})
    if not poses.poses:
        raise InputFileError(path, "field 'poses': expected at least one joint configuration, got none")
    for i, q in enumerate(poses.poses):
        kinematics.check_joint_limits(model, q, where=f"{path}: poses[{i}]")
    return poses


def board_field(spec: BoardSpec) -> str | BoardSpec:
    """The manifest's ``board``: the preset name when ``spec`` is exactly a preset, else the spec."""
    if spec.name in boards.preset_names() and boards.load_board(spec.name) == spec:
        return spec.name
    return spec


def ground_truth(scene: RobotScene) -> GroundTruth:
    K = np.asarray(scene.camera.K, dtype=np.float64).tolist()
    if scene.mode == "eye_to_hand":
        return GroundTruth(
            mode="eye_to_hand",
            T_cam_in_world=scene.camera.T_cam_in_world.tolist(),
            T_board_in_hand=scene.T_board_in_hand.tolist(),
            K=K,
            dist=[0.0] * 5,
            board_scale=scene.board_scale,
        )
    return GroundTruth(
        mode="eye_in_hand",
        T_cam_in_hand=scene.T_cam_in_hand.tolist(),
        T_board_in_world=scene.T_board_in_world.tolist(),
        K=K,
        dist=[0.0] * 5,
        board_scale=scene.board_scale,
    )


def write_sim_capture(
    out_dir: Path,
    scene: RobotScene,
    poses_rad: np.ndarray,
    rng: np.random.Generator,
    sigma_dn: float = 2.0,
    blur_sigma_px: float = 0.5,
    progress: Callable[[int], object] | None = None,
    noise: NoiseDraws | None = None,
) -> tuple[CaptureManifest, GroundTruth]:
    """Render (N, n_joints) poses [rad] into ``out_dir`` (capture.json, frames/NNN.png, ground_truth.json).

    All poses are checked (count, limits) before anything is written. ``progress(i)`` is called after
    frame i is written. Images get :func:`~exocal.sim.noise.add_sensor_noise` (sigma_dn = blur = 0 gives
    clean renders), in a writer thread while the next frame renders; the noise is drawn from ``rng`` on
    another thread ahead of the frames, or taken from ``noise`` (:class:`~exocal.sim.noise.NoiseDraws` of
    ``rng`` at ``sigma_dn``, started earlier, e.g. before the scene was built): the same images either way.
    """
    q_all = np.asarray(poses_rad, dtype=np.float64)
    if q_all.ndim != 2 or len(q_all) == 0:
        raise ValueError(f"poses_rad: expected an (N, {len(scene.joint_names)}) array, got shape {q_all.shape}")
    for i, q in enumerate(q_all):
        kinematics.check_joint_limits(scene, q, where=f"pose {i}")
    check_levels(sigma_dn, blur_sigma_px)
    out = Path(out_dir)
    w, h = scene.camera.image_size
    if noise is not None and (noise.sigma_dn != sigma_dn or (sigma_dn > 0 and noise.shape != (h, w, 3))):
        raise ValueError(
            f"noise: drawn at sigma_dn {noise.sigma_dn} for frames of shape {noise.shape}; "
            f"the capture adds sigma_dn {sigma_dn} to frames of shape {(h, w, 3)}"
        )
    with contextlib.ExitStack() as stack:
        draws = noise if noise is not None else stack.enter_context(NoiseDraws(rng, (h, w, 3), sigma_dn, len(q_all)))
        frames = _render_frames(out, scene, q_all, draws, blur_sigma_px, progress)
    manifest = CaptureManifest(
        format="exocal.capture/1",
        mode=scene.mode,
        board=board_field(scene.board),
        camera=CameraInfo(name="scene", image_size=scene.camera.image_size, K=None, dist=None),
        robot=RobotInfo(model=scene.name, joint_names=list(scene.joint_names)),
        frames=frames,
    )
    gt = ground_truth(scene)
    io.save_model(gt, out / "ground_truth.json")
    io.save_model(manifest, out / "capture.json")
    return manifest, gt


def _render_frames(
    out: Path,
    scene: RobotScene,
    q_all: np.ndarray,
    draws: NoiseDraws,
    blur_sigma_px: float,
    progress: Callable[[int], object] | None,
) -> list[FrameRecord]:
    width = max(3, len(str(len(q_all) - 1)))
    t0 = datetime.now(timezone.utc).replace(microsecond=0)
    frames = []
    # the main thread renders frame i + 1 while a writer thread adds the noise of frame i and writes it
    # (both release the GIL); it takes the frames' noise draws in frame order, so a seed gives the same images
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-capture-writer") as writer:
        pending: deque[Future[None]] = deque()
        written = 0
        for i, q in enumerate(q_all):
            T_hand_in_world = scene.T_hand_in_world(q)
            rel = f"frames/{i:0{width}d}.png"
            pending.append(writer.submit(_write_frame, out / rel, scene.render(q), draws, blur_sigma_px))
            stamp = (t0 + timedelta(seconds=i)).isoformat().replace("+00:00", "Z")
            frames.append(
                FrameRecord(
                    image=rel, T_hand_in_world=T_hand_in_world.tolist(), joint_positions=q.tolist(), stamp=stamp
                )
            )
            while pending and (len(pending) >= _FRAMES_IN_FLIGHT or i == len(q_all) - 1):
                pending.popleft().result()  # the writer's error, if any (on exit the rest are waited for)
                if progress is not None:
                    progress(written)
                written += 1
    return frames


def _write_frame(path: Path, clean: np.ndarray, draws: NoiseDraws, blur_sigma_px: float) -> None:
    io.atomic_write_with(path, _png_writer(apply_sensor_noise(clean, draws.take(), blur_sigma_px=blur_sigma_px)))


def _png_writer(image: np.ndarray) -> Callable[[Path], None]:
    def write(path: Path) -> None:
        if not cv2.imwrite(str(path), image, FRAME_PNG_PARAMS):
            raise InputFileError(path, "cv2.imwrite failed")

    return write
