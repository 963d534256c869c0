"""The views of bench/bench_rerender.py: jittered pose sets, the pose generator's checks, cached renders.

A pose set is the 20 poses of ``examples/panda_calib_poses.json`` with every joint jittered by N(0, jitter)
(one seeded ``np.random.Generator``); a view the pose generator refuses (:func:`accept_as_generator`) is
jittered again from its pose. The sets are rendered by the scene of ``exocal solve --sim`` and cached as PNGs,
keyed by the joint positions and the camera.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from exocal.geometry import se3

#: A view counts as "off the truth" when a detected corner is this far from its true projection [px] (measured:
#: views the pose generator accepts <= 0.16 px; a marker partly hidden by a link 1.7-2.8 px).
OFF_TRUTH_PX = 0.5


def pose_sets(
    rng: np.random.Generator, q0_rad: np.ndarray, n_sets: int, jitter_rad: float, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """(n_sets, n_views, n_joints) [rad]: ``q0_rad`` (n_views, n_joints) jittered by N(0, jitter), within limits."""
    q = q0_rad[None] + rng.normal(0.0, jitter_rad, (n_sets, *q0_rad.shape))
    return np.clip(q, lower + 1e-3, upper - 1e-3)


def accept_as_generator() -> Callable[[np.ndarray], bool]:
    """The pose generator's geometric checks (:func:`exocal.sim.poses.pose_features`: board in view with a margin,
    facing the camera, markers large enough, clear of the table and not hidden by a link) for the default scene."""
    from exocal import boards
    from exocal.geometry.kinematics import panda
    from exocal.sim.camera import DEFAULT_CAMERA
    from exocal.sim.poses import pose_features
    from exocal.sim.scene import DEFAULT_BOARD, DEFAULT_T_BOARD_IN_HAND

    arm, spec = panda(), boards.load_board(DEFAULT_BOARD)
    return lambda q: pose_features(arm, q, DEFAULT_CAMERA, DEFAULT_T_BOARD_IN_HAND, spec) is not None


def redraw_rejected(
    rng: np.random.Generator,
    sets_q: np.ndarray,
    q0_rad: np.ndarray,
    jitter_rad: float,
    lower: np.ndarray,
    upper: np.ndarray,
    accept: Callable[[np.ndarray], bool],
    max_tries: int = 200,
) -> tuple[np.ndarray, int]:
    """``sets_q`` with every view that ``accept`` refuses jittered again from its ``q0_rad`` pose until accepted;
    (the sets, the number of views redrawn). A view no draw makes acceptable in ``max_tries`` raises."""
    out = sets_q.copy()
    redrawn = 0
    for k in range(out.shape[0]):
        for v in range(out.shape[1]):
            tries = 0
            while not accept(out[k, v]):
                if tries == max_tries:
                    raise RuntimeError(f"view {v}: no jitter of {jitter_rad} rad accepted in {max_tries} draws")
                out[k, v] = np.clip(
                    q0_rad[v] + rng.normal(0.0, jitter_rad, q0_rad.shape[1]), lower + 1e-3, upper - 1e-3
                )
                tries += 1
            redrawn += tries > 0
    return out, redrawn


def _key(q_rad: np.ndarray, scene_tag: str) -> str:
    h = hashlib.sha1(np.ascontiguousarray(q_rad, dtype=np.float64).tobytes())
    h.update(scene_tag.encode())
    return h.hexdigest()[:16]


class Renders:
    """Renders of pose sets by the scene of ``exocal solve --sim``, cached as PNGs (opened on the first miss)."""

    def __init__(self, cache: Path | None) -> None:
        from exocal.sim import camera as simcam
        from exocal.sim.capture import CAPTURE_SAMPLES

        self.cache = cache
        cam = simcam.DEFAULT_CAMERA
        self.T_cam_in_world = cam.T_cam_in_world.copy()
        self.tag = f"{cam.K.tobytes().hex()}{cam.T_cam_in_world.tobytes().hex()}{cam.image_size}{CAPTURE_SAMPLES}"
        self._scene: Any = None
        self.rendered = 0

    def scene(self) -> Any:
        if self._scene is None:
            from exocal.sim.capture import CAPTURE_SAMPLES
            from exocal.sim.scene import RobotScene

            self._scene = RobotScene(offscreen_samples=CAPTURE_SAMPLES)
        return self._scene

    def board(self) -> Any:
        from exocal import boards
        from exocal.sim.scene import DEFAULT_BOARD

        return boards.load_board(DEFAULT_BOARD)

    def render(self, q_rad: np.ndarray) -> list[np.ndarray]:
        """BGR images (H, W, 3) uint8 of the views ``q_rad`` (n_views, n_joints) [rad]."""
        import cv2

        from exocal.geometry import kinematics

        folder = None if self.cache is None else self.cache / _key(q_rad, self.tag)
        out = []
        for k, qk in enumerate(q_rad):
            path = None if folder is None else folder / f"{k:02d}.png"
            if path is not None and path.exists():
                img = cv2.imread(str(path))
                if img is not None:
                    out.append(img)
                    continue
            kinematics.check_joint_limits(self.scene(), qk)
            img = self.scene().render(qk)
            self.rendered += 1
            if path is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(".tmp.png")
                cv2.imwrite(str(tmp), img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
                tmp.rename(path)
            out.append(img)
        return out

    def close(self) -> None:
        if self._scene is not None:
            self._scene.close()
            self._scene = None


def corner_errors_px(obs: Sequence[Any], q_rad: np.ndarray) -> list[float]:
    """Per view: the largest distance [px] of a detected corner from its true projection (nan: not detected)."""
    from exocal.geometry.kinematics import panda
    from exocal.sim.camera import DEFAULT_CAMERA
    from exocal.sim.scene import DEFAULT_T_BOARD_IN_HAND
    from exocal.vision import pnp

    arm, cam = panda(), DEFAULT_CAMERA
    out = []
    for o, q in zip(obs, q_rad, strict=True):
        if o is None:
            out.append(float("nan"))
            continue
        T_board_in_cam = se3.invert(cam.T_cam_in_world) @ arm.T_hand_in_world(q) @ DEFAULT_T_BOARD_IN_HAND
        true_px = pnp.project(o.object_points_m, T_board_in_cam, cam.K, np.zeros(5))
        out.append(float(np.linalg.norm(o.image_points_px - true_px, axis=1).max()))
    return out
