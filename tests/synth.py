"""Synthetic hand-eye scenes with known truth (no rendering engine): shared by several tests."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from exocal import boards
from exocal.geometry import se3
from exocal.schema import BoardSpec, CaptureManifest, GroundTruth
from exocal.vision import pnp
from exocal.vision.detect import BoardObservation

K_TRUE = np.array([[1400.0, 0.0, 955.0], [0.0, 1402.0, 545.0], [0.0, 0.0, 1.0]])
SIZE = (1920, 1080)


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """OpenCV camera (z forward, y down) at ``eye`` looking at ``target``, world z up."""
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, -1.0])
    x = x / np.linalg.norm(x)
    return se3.make_T(np.stack([x, np.cross(z, x), z], 1), eye)


@dataclass
class Scene:
    mode: str
    board: BoardSpec
    T_cam_in_mount: np.ndarray  # camera in its mount (world: eye_to_hand, hand: eye_in_hand)
    T_board_in_mount: np.ndarray  # board in its mount (hand: eye_to_hand, world: eye_in_hand)
    T_hand_in_world: list[np.ndarray]
    T_board_in_cam: list[np.ndarray]
    K: np.ndarray
    dist: np.ndarray
    scale: float


def make_scene(
    rng: np.random.Generator,
    n: int = 20,
    mode: str = "eye_to_hand",
    scale: float = 1.0,
    rot_sigma_rad: float = 0.35,
    dist: np.ndarray | None = None,
    board: str = "even-larger-4x4",
) -> Scene:
    spec = boards.load_board(board)
    dist = np.zeros(5) if dist is None else dist
    target = np.array([0.5, 0.0, 0.4])
    if mode == "eye_to_hand":
        T_cam_in_mount = look_at(np.array([1.5, 0.3, 0.8]), target)  # camera in world
        T_board_in_mount = se3.make_T(se3.rpy_to_R([0.1, -1.4, 0.2]), [0.03, -0.05, 0.07])  # board in hand
    else:
        T_cam_in_mount = se3.make_T(se3.rpy_to_R([0.05, -0.1, 1.5]), [0.06, 0.02, 0.04])  # camera in hand
        T_board_in_mount = se3.make_T(se3.rpy_to_R([0.02, 0.03, 0.4]), [0.55, 0.05, 0.01])  # board in world, facing up
    Th, Tbc = [], []
    while len(Th) < n:
        if mode == "eye_to_hand":
            p = target + rng.uniform(-0.15, 0.15, 3)
            T_b = look_at(p, T_cam_in_mount[:3, 3])  # board z towards the camera
            T_b[:3, :3] = T_b[:3, :3] @ se3.rpy_to_R(rng.normal(0, rot_sigma_rad, 3))
            T_h = T_b @ se3.invert(T_board_in_mount)
            T = se3.invert(T_cam_in_mount) @ T_h @ T_board_in_mount
        else:
            eye = T_board_in_mount[:3, 3] + np.array([0, 0, 0.45]) + rng.uniform(-0.12, 0.12, 3)
            T_cam = look_at(eye, T_board_in_mount[:3, 3] + rng.uniform(-0.03, 0.03, 3))
            T_cam[:3, :3] = T_cam[:3, :3] @ se3.rpy_to_R(rng.normal(0, rot_sigma_rad / 2, 3))
            T_h = T_cam @ se3.invert(T_cam_in_mount)
            T = se3.invert(T_cam) @ T_board_in_mount
        uv = pnp.project(boards.geometry(spec, scale).points, T, K_TRUE, dist)
        if T[2, 2] > -0.3 or (uv < 5).any() or (uv[:, 0] > SIZE[0] - 5).any() or (uv[:, 1] > SIZE[1] - 5).any():
            continue
        Th.append(T_h)
        Tbc.append(T)
    return Scene(mode, spec, T_cam_in_mount, T_board_in_mount, Th, Tbc, K_TRUE.copy(), dist, scale)


def observations(scene: Scene, rng: np.random.Generator, noise_px: float = 0.15) -> list[BoardObservation | None]:
    geo = boards.geometry(scene.board)
    X = geo.points  # marker corners (grid) or chessboard corners (ChArUco)
    out: list[BoardObservation | None] = []
    for T in scene.T_board_in_cam:
        uv = pnp.project(X * scene.scale, T, scene.K, scene.dist) + rng.normal(0, noise_px, (len(X), 2))
        out.append(BoardObservation(scene.board, geo.point_ids, X, uv))
    return out


def board_image_in_camera(
    spec: BoardSpec,
    T_board_in_cam: np.ndarray,
    K: np.ndarray,
    size=SIZE,
    scale: float = 1.0,
    ss: int = 4,
    lens_blur_px: float = 0.0,
) -> np.ndarray:
    """BGR image of the board (white quiet zone, grey background) seen by a pinhole camera: a homography warp,
    ``ss`` x supersampled, blurred by a Gaussian lens of ``lens_blur_px`` [px] at that resolution, then
    box-filtered down (each pixel integrates the light over its area)."""
    px_per_m = 200.0 / spec.marker_length_m  # 200 px markers: whole cells (8) and whole separation px
    quiet = 0.2  # quiet zone: fraction of the marker length on every side
    core = boards.board_image(spec, px_per_m)
    pad = round(quiet * spec.marker_length_m * px_per_m)
    img = cv2.copyMakeBorder(core, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    w_m, h_m = boards.extent_m(spec)
    # board-image pixel (u, v) -> board frame (x, y): x = (u + 0.5 - pad) / ppm - w/2, y = h/2 - (v + 0.5 - pad) / ppm
    s = scale / px_per_m
    A = np.array([[s, 0, (0.5 - pad) * s - w_m * scale / 2], [0, -s, h_m * scale / 2 - (0.5 - pad) * s], [0, 0, 1]])
    R, t = T_board_in_cam[:3, :3], T_board_in_cam[:3, 3]
    H = K @ np.column_stack([R[:, 0], R[:, 1], t]) @ A
    # hi-res pixel centres: x_hi = ss * x + (ss - 1) / 2 for a low-res pixel centre x
    S = np.array([[ss, 0, (ss - 1) / 2], [0, ss, (ss - 1) / 2], [0, 0, 1]])
    big = cv2.warpPerspective(
        img,
        S @ H,
        (size[0] * ss, size[1] * ss),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=110,
    )
    if lens_blur_px > 0:
        big = cv2.GaussianBlur(big.astype(np.float32), (0, 0), lens_blur_px * ss)
    out = np.clip(np.rint(cv2.resize(big, size, interpolation=cv2.INTER_AREA)), 0, 255).astype(np.uint8)
    return cv2.cvtColor(out, cv2.COLOR_GRAY2BGR)


def write_capture(folder: Path, scene: Scene, with_K: bool = False, frames: list[int] | None = None) -> None:
    """A capture folder (SPEC section 4) of homography-rendered frames, with ground_truth.json."""
    (folder / "frames").mkdir(parents=True, exist_ok=True)
    recs = []
    for k in frames if frames is not None else range(len(scene.T_hand_in_world)):
        name = f"frames/{k:03d}.png"
        cv2.imwrite(
            str(folder / name), board_image_in_camera(scene.board, scene.T_board_in_cam[k], scene.K, scale=scene.scale)
        )
        recs.append(
            {"image": name, "T_hand_in_world": scene.T_hand_in_world[k].tolist(), "stamp": "2026-12-12T10:00:00Z"}
        )
    manifest = {
        "format": "exocal.capture/1",
        "mode": scene.mode,
        "board": scene.board.name,
        "camera": {"name": "scene", "image_size": list(SIZE), "K": scene.K.tolist() if with_K else None, "dist": None},
        "frames": recs,
    }
    CaptureManifest.model_validate(manifest)
    (folder / "capture.json").write_text(__import__("json").dumps(manifest, indent=1))
    e2h = scene.mode == "eye_to_hand"
    gt = GroundTruth(
        mode=scene.mode,  # type: ignore[arg-type]
        T_cam_in_world=scene.T_cam_in_mount.tolist() if e2h else None,
        T_board_in_hand=scene.T_board_in_mount.tolist() if e2h else None,
        T_cam_in_hand=None if e2h else scene.T_cam_in_mount.tolist(),
        T_board_in_world=None if e2h else scene.T_board_in_mount.tolist(),
        K=scene.K.tolist(),
        dist=scene.dist.tolist(),
        board_scale=scene.scale,
    )
    (folder / "ground_truth.json").write_text(gt.model_dump_json(indent=1))


def scene_from_board_poses(
    T_board_in_cam: list[np.ndarray], mode: str = "eye_to_hand", scale: float = 1.0, board: str = "even-larger-4x4"
) -> Scene:
    """A scene with the fixed ``T_cam_in_mount``/``T_board_in_mount`` of :func:`make_scene` and the given
    board views (robot poses follow)."""
    ref = make_scene(np.random.default_rng(0), 1, mode, board=board)
    if mode == "eye_to_hand":  # T_board_in_cam = inv(T_cam_in_world) T_hand_in_world T_board_in_hand
        Th = [ref.T_cam_in_mount @ T @ se3.invert(ref.T_board_in_mount) for T in T_board_in_cam]
    else:  # T_board_in_cam = inv(T_cam_in_hand) inv(T_hand_in_world) T_board_in_world
        Th = [se3.invert(ref.T_cam_in_mount @ T @ se3.invert(ref.T_board_in_mount)) for T in T_board_in_cam]
    views = [np.asarray(T) for T in T_board_in_cam]
    return Scene(
        mode, ref.board, ref.T_cam_in_mount, ref.T_board_in_mount, Th, views, K_TRUE.copy(), np.zeros(5), scale
    )


def edit_manifest(folder: Path, fn: Callable[[dict], object]) -> None:
    """Apply ``fn`` to the parsed capture.json of ``folder`` and write it back (for bad-input tests)."""
    p = folder / "capture.json"
    m = json.loads(p.read_text())
    fn(m)
    p.write_text(json.dumps(m))


#: Per-pose hand pose errors of :func:`fk_noisy_scene` (1 sigma per axis): position [m], rotation [rad].
FK_POS_M = 0.5e-3
FK_ROT_RAD = float(np.radians(0.03))


def fk_noisy_scene(seed: int, n: int = 20) -> tuple[Scene, list[BoardObservation | None], list[np.ndarray]]:
    """(scene, observations with 0.1 px noise, (4, 4) hand poses with robot FK errors) of ``n`` poses."""
    rng = np.random.default_rng(seed)
    s = make_scene(rng, n)
    obs = observations(s, rng, 0.1)
    noisy = [
        T @ se3.make_T(se3.rotvec_to_R(rng.normal(0, FK_ROT_RAD, 3)), rng.normal(0, FK_POS_M, 3))
        for T in s.T_hand_in_world
    ]
    return s, obs, noisy
