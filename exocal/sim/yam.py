"""YAM bimanual scene: two YAM arms with 3x3 base boards on their mounts, one scene camera.

The arm MJCF comes from the ``yam-common`` package (``yam_common/robot_models/yam/yam.xml``)
or ``robot_xml``. Each arm's base body sits at ``T_base_in_world`` on the table; its board
is mounted at the station's ``T_board_in_base`` (mirror_x already applied by
:mod:`exocal.station`). A mirrored mount puts the board behind the base (-x), so that arm is
yawed by 180 deg to face its board towards the camera. The scene is static: the clean
image is rendered once and each frame adds its own sensor noise (independent per frame).

The clean image is rendered at SUPERSAMPLE x the resolution and area-averaged down (sensor
pixels integrate light), then blurred by a Gaussian lens (LENS_BLUR_PX); the print's black ink
reflects INK_REFLECTANCE of the paper.

Board texture and camera come from :mod:`exocal.sim.board_mount` and :mod:`exocal.sim.camera`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import mujoco
import numpy as np

from exocal.baseboard.station import Station
from exocal.errors import ExocalError
from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.schema import CameraIntrinsics
from exocal.sim.board_mount import add_board
from exocal.sim.camera import DEFAULT_CAMERA, SimCamera, add_camera, look_at
from exocal.sim.environment import add_environment
from exocal.sim.panda_model import set_pose

CAMERA_NAME = "scene"
#: Base height above the table top [m] (the mounts put the board face a little below the base origin).
BASE_Z_M = 0.02
#: Half the distance between the two arm bases [m] (left at +y, right at -y).
HALF_SPACING_M = 0.3
#: Scene camera: in front of the boards, ~1.2 m away, looking down ~30 deg from vertical.
CAMERA_EYE_M = np.array([0.80, 0.0, 1.06])
CAMERA_TARGET_M = np.array([0.175, 0.0, 0.02])
#: Per-pixel sensor noise [DN, 1 sigma] and per-frame exposure jitter (relative, 1 sigma).
NOISE_DN = 2.5
GAIN_JITTER = 0.01
#: The scene camera is rendered at this many times its resolution and area-averaged down, like a
#: sensor's pixels integrate light (MuJoCo alone point-samples a mip-filtered texture at each pixel
#: centre, a blur that a real lens and sensor do not have).
SUPERSAMPLE = 3
#: Black ink's albedo relative to the paper: printed black reflects a few percent, so the board's
#: black is not clipped at 0 DN (where sensor noise would be rectified and bias every edge).
INK_REFLECTANCE = 0.08
#: Gaussian lens blur [px, sigma] of the scene camera: a real lens and demosaicing blur at least this much,
#: and it is what biases corner fits on these small, tightly spaced markers (see exocal.photometric).
LENS_BLUR_PX = 0.5
#: Arm pose while calibrating [rad]: each arm swung out sideways (joint1) so it never hides its board.
REST_QPOS = (-1.57, 0.0, 0.0, 0.0, 0.0, 0.0)


def default_robot_xml() -> Path:
    try:
        import yam_common
    except ImportError as exc:  # pragma: no cover - dependency of exocal
        raise ExocalError("the YAM model needs the 'yam-common' package: pip install yam-common") from exc
    path = Path(yam_common.__file__).resolve().parent / "robot_models" / "yam" / "yam.xml"
    if not path.is_file():
        raise ExocalError(f"yam-common has no {path}; pass `robot_xml` with a YAM MJCF")
    return path


def default_camera() -> SimCamera:
    """1080p scene camera (the RealSense-like K of the Panda scene) ~1.2 m from the boards."""
    return SimCamera(DEFAULT_CAMERA.K, DEFAULT_CAMERA.image_size, look_at(CAMERA_EYE_M, CAMERA_TARGET_M))


def default_base_poses(station: Station) -> dict[str, Array]:
    """(4, 4) base poses in the world: left at +y, right at -y; a mirrored mount's arm is yawed 180 deg."""
    out = {}
    for arm in station.arms.values():
        y = HALF_SPACING_M if arm.side == "left" else -HALF_SPACING_M
        if len(station.arms) == 1:
            y = 0.0
        yaw = np.pi if arm.mirror_x else 0.0
        out[arm.name] = se3.make_T(se3.rpy_to_R([0.0, 0.0, yaw]), [0.0, y, BASE_Z_M])
    return out


@dataclass(frozen=True)
class YamTruth:
    T_cam_in_world: Array  # (4, 4) OpenCV camera
    T_base_in_world: dict[str, Array]  # arm name -> (4, 4)

    def T_cam_in_base(self, arm: str) -> Array:
        return se3.invert(self.T_base_in_world[arm]) @ self.T_cam_in_world

    def T_right_base_in_left_base(self, left: str, right: str) -> Array:
        return se3.invert(self.T_base_in_world[left]) @ self.T_base_in_world[right]


class YamScene:
    """Compiled MuJoCo model of the station's YAM arms, boards and scene camera."""

    def __init__(
        self,
        station: Station,
        camera: SimCamera | None = None,
        robot_xml: Path | str | None = None,
        base_poses: dict[str, Array] | None = None,
        supersample: int = SUPERSAMPLE,
        lens_blur_px: float = LENS_BLUR_PX,
    ) -> None:
        self.station = station
        self.camera = camera or default_camera()
        xml = Path(robot_xml) if robot_xml is not None else default_robot_xml()
        if not xml.is_file():
            raise ExocalError(f"`robot_xml` {xml}: file not found (expected a YAM MJCF)")
        poses = base_poses or default_base_poses(station)
        spec = mujoco.MjSpec()
        add_environment(spec)
        for arm in station.arms.values():
            base = spec.worldbody.add_body()
            base.name = f"{arm.name}_base"
            set_pose(base, poses[arm.name])
            try:
                child = mujoco.MjSpec.from_file(str(xml))
            except Exception as exc:
                raise ExocalError(f"{xml}: not a loadable MJCF: {exc}") from exc
            spec.attach(child, frame=base.add_frame(), prefix=f"{arm.name}_")
            add_board(
                spec, base, arm.board, arm.T_board_in_base, name=f"{arm.name}_board", ink_reflectance=INK_REFLECTANCE
            )
        self.supersample = supersample
        self.lens_blur_px = lens_blur_px
        add_camera(spec, CAMERA_NAME, self.camera.scaled(supersample))
        w, h = self.camera.scaled(supersample).image_size
        spec.visual.global_.offwidth = max(w, 640)
        spec.visual.global_.offheight = max(h, 480)
        spec.visual.quality.offsamples = 4
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        for arm in station.arms.values():
            for j, q in enumerate(REST_QPOS, start=1):
                jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, f"{arm.name}_joint{j}")
                if jid >= 0:
                    self.data.qpos[self.model.jnt_qposadr[jid]] = q
        mujoco.mj_forward(self.model, self.data)
        self.truth = YamTruth(self.camera.T_cam_in_world, dict(poses))
        self._clean: np.ndarray | None = None
        self._renderer: Any = None

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics(K=self.camera.K.tolist(), dist=[0.0] * 5, image_size=self.camera.image_size)

    def render_clean(self) -> np.ndarray:
        """(H, W, 3) uint8 BGR noise-free render (cached: the scene is static)."""
        if self._clean is None:
            w, h = self.camera.scaled(self.supersample).image_size
            self._renderer = mujoco.Renderer(self.model, height=h, width=w)
            self._renderer.update_scene(self.data, camera=CAMERA_NAME)
            rgb = self._renderer.render()
            if self.lens_blur_px > 0.0:  # the lens blurs the light before the pixels integrate it
                rgb = cv2.GaussianBlur(rgb.astype(np.float32), (0, 0), self.lens_blur_px * self.supersample)
            if self.supersample > 1:
                rgb = cv2.resize(rgb, self.camera.image_size, interpolation=cv2.INTER_AREA)
            rgb = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
            self._clean = np.ascontiguousarray(rgb[:, :, ::-1])
            self._renderer.close()
            self._renderer = None
        return self._clean

    def noisy_frame(self, rng: np.random.Generator, noise_dn: float = NOISE_DN) -> np.ndarray:
        """One frame: the clean render with its own exposure jitter and Gaussian sensor noise."""
        clean = self.render_clean().astype(np.float32)
        gain = 1.0 + GAIN_JITTER * rng.standard_normal()
        noisy = clean * gain + rng.normal(0.0, noise_dn, size=clean.shape).astype(np.float32)
        return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)

    def frames(self, n: int, rng: np.random.Generator, noise_dn: float = NOISE_DN) -> Iterator[tuple[str, np.ndarray]]:
        """``n`` labelled noisy frames ``("sim_000", BGR)``."""
        for i in range(n):
            yield f"sim_{i:03d}", self.noisy_frame(rng, noise_dn)


class YamSimSource:
    """A finite frame source of ``n`` noisy renders (the simulated scene camera of ``pool-pnp`` / ``bimanual``)."""

    live = False

    def __init__(self, scene: YamScene, n: int, rng: np.random.Generator) -> None:
        self.scene, self.n, self.rng, self.name = scene, n, rng, "sim"

    def frames(self) -> Iterator[tuple[str, np.ndarray]]:
        yield from self.scene.frames(self.n, self.rng)

    def close(self) -> None:
        pass


class YamSimCamera:
    """The scene camera as a live Camera (``grab`` returns a new noisy frame)."""

    def __init__(self, scene: YamScene, rng: np.random.Generator) -> None:
        self.scene, self.rng, self.name = scene, rng, "sim"

    @property
    def image_size(self) -> tuple[int, int]:
        return self.scene.camera.image_size

    def intrinsics_hint(self) -> CameraIntrinsics:
        return self.scene.intrinsics

    def grab(self) -> np.ndarray:
        return self.scene.noisy_frame(self.rng)

    def close(self) -> None:
        pass
