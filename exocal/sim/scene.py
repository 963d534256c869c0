"""The simulated calibration scene: a Panda (or any MJCF or URDF) with a board, a camera, and a renderer.

eye_to_hand: the board is mounted on the hand at ``T_board_in_hand`` and the
scene camera is fixed in the world. eye_in_hand: the board is fixed in the
world at ``T_board_in_world`` and the scene camera rides on the hand at
``T_cam_in_hand``. FK comes from the same compiled MuJoCo model that renders.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import cv2
import mujoco
import numpy as np
from numpy.typing import ArrayLike

from exocal import boards
from exocal.errors import ExocalError
from exocal.geometry import conventions, se3
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec
from exocal.sim import camera as simcam
from exocal.sim.board_mount import BOARD_THICKNESS_M, PLATE_THICKNESS_M, add_board
from exocal.sim.bracket import BRACKET_GEOM, add_bracket, place_bracket
from exocal.sim.environment import BOARD_GROUP, add_environment
from exocal.sim.robot_spec import robot_spec

DEFAULT_BOARD = "even-larger-4x4"

#: Board frame in the Panda hand frame: on a plate beside the gripper, 0.083 m along the hand z,
#: facing outwards along the hand's +x, tilted a little about two axes.
DEFAULT_T_BOARD_IN_HAND: np.ndarray = se3.make_T(
    np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]) @ se3.rpy_to_R([0.21, -0.13, 0.09]),
    [0.071, 0.012, 0.083],
)
#: eye_in_hand: a wrist camera beside the gripper looking along the hand z, toward the fingertips.
DEFAULT_T_CAM_IN_HAND: np.ndarray = se3.make_T(
    np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) @ se3.rpy_to_R([0.21, 0.0, 0.03]),
    [0.066, 0.011, 0.018],
)
#: eye_in_hand: a board lying face up on the table in front of the robot.
DEFAULT_T_BOARD_IN_WORLD: np.ndarray = se3.make_T(
    se3.rpy_to_R([0.0, 0.0, 0.31]), [0.52, -0.06, BOARD_THICKNESS_M + PLATE_THICKNESS_M]
)
SCENE_CAMERA = "scene"
VIEW_CAMERA = "exocal_view"
#: Multisampling of the offscreen buffer (MuJoCo's ``visual.quality.offsamples``): smooth robot and
#: board outlines in pictures. The board's print is a texture, filtered once per pixel with or without
#: multisampling, so its corners do not depend on it (:data:`exocal.sim.capture.CAPTURE_SAMPLES`).
DEFAULT_OFFSCREEN_SAMPLES = 4
#: The key light's shadow map: SHADOW_MAP_PX square over SHADOW_CLIP x the model's extent on each side of
#: the light's axis (MuJoCo's ``visual.quality.shadowsize`` and ``visual.map.shadowclip``). 2048 px over
#: half the clip keeps the same texel grid and costs ~0.2 s less per `solve --sim` on 2 idle cores, but it
#: moved one noise seed of the sim accuracy benchmark from 0.005 to 0.010 mm; the sim is the regression
#: test, so its frames stay as they were (docs/benchmarks.md, "Current main").
SHADOW_MAP_PX = 4096
SHADOW_CLIP = 1.0


class RobotScene:
    """MuJoCo model + data + offscreen renderers for one calibration setup: the built-in Panda or any MJCF arm.

    ``camera`` gives K and the image size; its ``T_cam_in_world`` places the scene camera in
    eye_to_hand only (eye_in_hand places it at ``T_cam_in_hand``; use :meth:`T_cam_in_world_at`).
    ``offscreen_samples``: multisamples per pixel of the renders (0: none, half the render time).
    """

    def __init__(
        self,
        board: BoardSpec | None = None,
        T_board_in_hand: np.ndarray | None = None,
        camera: simcam.SimCamera | None = None,
        mode: Literal["eye_to_hand", "eye_in_hand"] = "eye_to_hand",
        T_board_in_world: np.ndarray | None = None,
        T_cam_in_hand: np.ndarray | None = None,
        board_scale: float = 1.0,
        robot_xml: str | None = None,
        hand_body: str | None = None,
        offscreen_samples: int = DEFAULT_OFFSCREEN_SAMPLES,
    ) -> None:
        if mode not in ("eye_to_hand", "eye_in_hand"):
            raise ExocalError(f"unknown mode '{mode}': expected eye_to_hand or eye_in_hand")
        if not board_scale > 0:
            raise ExocalError(f"board_scale must be > 0, got {board_scale}")
        if offscreen_samples not in (0, 1, 2, 4, 8):
            raise ExocalError(f"offscreen_samples must be one of 0, 1, 2, 4, 8 (per pixel), got {offscreen_samples}")
        self.board = board if board is not None else boards.load_board(DEFAULT_BOARD)
        #: robot model name (``RobotModel.name``): "panda" or the MJCF file's stem
        self.name = "panda" if robot_xml is None else f"mjcf:{Path(robot_xml).name}"
        self.mode = mode
        self.board_scale = float(board_scale)
        self.camera = camera if camera is not None else simcam.DEFAULT_CAMERA
        self.T_board_in_hand = np.array(DEFAULT_T_BOARD_IN_HAND if T_board_in_hand is None else T_board_in_hand)
        self.T_board_in_world = np.array(DEFAULT_T_BOARD_IN_WORLD if T_board_in_world is None else T_board_in_world)
        self.T_cam_in_hand = np.array(DEFAULT_T_CAM_IN_HAND if T_cam_in_hand is None else T_cam_in_hand)

        spec, hand, joint_filter = robot_spec(robot_xml, hand_body)
        add_environment(spec)
        if mode == "eye_to_hand":
            board_body = add_board(spec, hand, self.board, self.T_board_in_hand, self.board_scale)
            add_bracket(hand, self.T_board_in_hand)
            simcam.add_camera(spec, SCENE_CAMERA, self.camera)
        else:
            board_body = add_board(spec, spec.worldbody, self.board, self.T_board_in_world, self.board_scale)
            cam_here = simcam.SimCamera(self.camera.K, self.camera.image_size, self.T_cam_in_hand)
            simcam.add_camera(hand, SCENE_CAMERA, cam_here)
        for g in board_body.geoms:
            g.group = BOARD_GROUP
        simcam.add_camera(spec, VIEW_CAMERA, self.camera)
        w, h = self.camera.image_size
        spec.visual.global_.offwidth = max(w, 1920)
        spec.visual.global_.offheight = max(h, 1080)
        spec.visual.quality.shadowsize = SHADOW_MAP_PX
        spec.visual.map.shadowclip = SHADOW_CLIP
        spec.visual.quality.offsamples = offscreen_samples
        try:
            self.model: Any = spec.compile()
        except ValueError as exc:
            raise ExocalError(f"cannot compile the simulation model: {exc}") from exc
        self.data: Any = mujoco.MjData(self.model)
        self.hand_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, hand.name)
        self.board_body_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, board_body.name)
        self.scene_cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, SCENE_CAMERA)
        self.view_cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, VIEW_CAMERA)
        self._bracket_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, BRACKET_GEOM)  # -1: none
        hinges = [
            j
            for j in range(self.model.njnt)
            if self.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and joint_filter(self.model, j)
        ]
        if not hinges:
            raise ExocalError(f"{robot_xml}: the model has no hinge joints above body '{hand.name}'")
        self.joint_names: tuple[str, ...] = tuple(self.model.joint(j).name for j in hinges)
        self._qpos_adr = np.array([self.model.jnt_qposadr[j] for j in hinges])
        self.lower_rad = np.array([self.model.jnt_range[j][0] for j in hinges])  # (n,) [rad]
        self.upper_rad = np.array([self.model.jnt_range[j][1] for j in hinges])  # (n,) [rad]
        self._renderers: dict[tuple[int, int], Any] = {}

    # --- kinematics -------------------------------------------------------------------

    def set_joints(self, q_rad: ArrayLike) -> None:
        """Set (n,) joints [rad] in model order and update the kinematics (bodies, cameras)."""
        q = np.asarray(q_rad, dtype=np.float64).reshape(-1)
        if len(q) != len(self.joint_names):
            raise ExocalError(
                f"joint positions: expected {len(self.joint_names)} joints "
                f"({', '.join(self.joint_names)}), got {len(q)}"
            )
        self.data.qpos[:] = self.model.qpos0
        self.data.qpos[self._qpos_adr] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def place_board(self, T_board_in_mount: ArrayLike) -> None:
        """Move the board to (4, 4) ``T_board_in_mount`` in its mount (the hand in eye_to_hand, with its
        bracket; the world in eye_in_hand) in the compiled model: a render at another board pose (e.g.
        a solved one) without building a second scene. Joints and renderers are kept."""
        T = np.asarray(T_board_in_mount, dtype=np.float64)
        if T.shape != (4, 4) or not se3.is_rigid(T):
            raise ExocalError(f"T_board_in_mount: expected a rigid (4, 4) pose, got shape {T.shape}")
        self.model.body_pos[self.board_body_id] = T[:3, 3]
        self.model.body_quat[self.board_body_id] = conventions.mj_quat_wxyz_from_R(T[:3, :3])
        if self.mode == "eye_to_hand":
            self.T_board_in_hand = T.copy()
            if self._bracket_id >= 0:
                place_bracket(self.model, self._bracket_id, T)
        else:
            self.T_board_in_world = T.copy()
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def current_joints(self) -> Array:
        """(n,) joint positions [rad] now in ``data`` (e.g. after dragging in the viewer)."""
        return np.array(self.data.qpos[self._qpos_adr], dtype=np.float64)

    def _body_T(self, body_id: int) -> Array:
        return se3.make_T(self.data.xmat[body_id].reshape(3, 3), self.data.xpos[body_id])

    def T_hand_in_world(self, q_rad: ArrayLike) -> Array:
        """(4, 4) hand pose in the world (robot base) from the MuJoCo model's FK."""
        self.set_joints(q_rad)
        return self._body_T(self.hand_id)

    def T_board_in_world_at(self, q_rad: ArrayLike) -> Array:
        """(4, 4) board frame in the world at joints ``q_rad`` (the rendered board)."""
        self.set_joints(q_rad)
        return self._body_T(self.board_body_id)

    def T_cam_in_world_at(self, q_rad: ArrayLike) -> Array:
        """(4, 4) OpenCV pose of the scene camera at joints ``q_rad`` (moves with the hand in eye_in_hand)."""
        self.set_joints(q_rad)
        T_mj = se3.make_T(self.data.cam_xmat[self.scene_cam_id].reshape(3, 3), self.data.cam_xpos[self.scene_cam_id])
        return conventions.T_cvcam_from_mjcam(T_mj)

    # --- rendering --------------------------------------------------------------------

    def _renderer(self, image_size: tuple[int, ...]) -> Any:
        w, h = _size(image_size)
        if w > self.model.vis.global_.offwidth or h > self.model.vis.global_.offheight:
            raise ExocalError(
                f"render size {w}x{h} exceeds the offscreen buffer "
                f"{self.model.vis.global_.offwidth}x{self.model.vis.global_.offheight}; pass a camera that large"
            )
        key = (w, h)
        if key not in self._renderers:
            self._renderers[key] = mujoco.Renderer(self.model, height=h, width=w)
        return self._renderers[key]

    def _draw(
        self, cam_id: int, image_size: tuple[int, ...], board: bool = True, segmentation: bool = False
    ) -> np.ndarray:
        r = self._renderer(image_size)
        opt = mujoco.MjvOption()
        opt.geomgroup[BOARD_GROUP] = 1 if board else 0
        r.update_scene(self.data, camera=cam_id, scene_option=opt)
        if segmentation:
            r.enable_segmentation_rendering()
            try:
                return np.array(r.render())
            finally:
                r.disable_segmentation_rendering()
        return cv2.cvtColor(r.render(), cv2.COLOR_RGB2BGR)  # a new array (8 ms -> 0.6 ms for 1080p)

    def render(self, q_rad: ArrayLike) -> np.ndarray:
        """(H, W, 3) BGR uint8 image of the scene camera at joints ``q_rad``."""
        self.set_joints(q_rad)
        return self._draw(self.scene_cam_id, self.camera.image_size)

    def _place_view(
        self, q_rad: ArrayLike, T_cam_in_world: ArrayLike, K: ArrayLike, image_size: tuple[int, ...]
    ) -> None:
        T_mj = conventions.T_mjcam_from_cvcam(np.asarray(T_cam_in_world, dtype=np.float64))
        self.model.cam_pos[self.view_cam_id] = T_mj[:3, 3]
        self.model.cam_quat[self.view_cam_id] = conventions.mj_quat_wxyz_from_R(T_mj[:3, :3])
        simcam.set_model_camera(self.model, self.view_cam_id, np.asarray(K, dtype=np.float64), _size(image_size))
        self.set_joints(q_rad)

    def render_view(
        self,
        q_rad: ArrayLike,
        T_cam_in_world: ArrayLike,
        K: ArrayLike,
        image_size: tuple[int, ...],
        board: bool = True,
    ) -> np.ndarray:
        """(H, W, 3) BGR uint8 image from any OpenCV pinhole (K (3, 3) [px]) at ``T_cam_in_world``."""
        self._place_view(q_rad, T_cam_in_world, K, image_size)
        return self._draw(self.view_cam_id, image_size, board=board)

    def segmentation(
        self,
        q_rad: ArrayLike,
        T_cam_in_world: ArrayLike,
        K: ArrayLike,
        image_size: tuple[int, ...],
        include_board: bool = False,
    ) -> np.ndarray:
        """(H, W) bool mask of the robot's pixels (links, hand, gripper, mount) seen from a pinhole.

        The board is always drawn (it hides what is behind it); ``include_board`` counts its pixels.
        """
        self._place_view(q_rad, T_cam_in_world, K, image_size)
        seg = self._draw(self.view_cam_id, image_size, board=True, segmentation=True)
        obj_id, obj_type = seg[:, :, 0], seg[:, :, 1]
        robot_geoms = np.flatnonzero(self.model.geom_bodyid != 0)
        if not include_board:
            robot_geoms = robot_geoms[self.model.geom_group[robot_geoms] != BOARD_GROUP]
        return np.asarray((obj_type == int(mujoco.mjtObj.mjOBJ_GEOM)) & np.isin(obj_id, robot_geoms))

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> RobotScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _size(image_size: tuple[int, ...]) -> tuple[int, int]:
    if len(image_size) != 2 or min(image_size) <= 0:
        raise ExocalError(f"image_size: expected (width, height) in pixels, got {tuple(image_size)}")
    return int(image_size[0]), int(image_size[1])
