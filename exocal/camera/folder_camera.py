"""``folder:<dir>``: import images someone already took, with the measured joints of each.

The folder holds images (``.png``, ``.jpg``, ``.jpeg``, ``.bmp``, ``.tif``, ``.tiff``; used in
sorted file-name order) and ``joints.json`` with one measured joint vector [rad] per image,
in the same order, either as a plain JSON list of lists::

    [[0.0, -0.5, 0.0, -2.2, 0.0, 1.9, 0.8], ...]

or as a pose list (``exocal.schema.PoseList``)::

    {"format": "exocal.poses/1", "robot": "panda", "joint_names": [...], "poses": [[...], ...]}
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exocal.errors import CameraError, ExocalError, InputFileError, SourceEndedError
from exocal.files.capture_folder import IMAGE_SUFFIXES, IMREAD_FLAGS
from exocal.geometry import kinematics
from exocal.geometry.kinematics import RobotModel
from exocal.geometry.se3 import Array
from exocal.schema import CameraIntrinsics, PoseList
from exocal.schema import json_io as io

JOINTS_FILE = "joints.json"


def load_joints_file(path: Path) -> tuple[list[Array], str | None, list[str] | None]:
    """(per-image (n,) [rad] vectors, robot name or None, joint names or None) from a list-of-lists or a PoseList
    JSON (whose vectors are in the order of its joint names)."""
    data = io.load_json(path)
    robot, names = None, None
    if isinstance(data, dict):
        poses = io.load_model(PoseList, path)
        rows: object = poses.poses
        robot, names = poses.robot, list(poses.joint_names)
    else:
        rows = data
    if not isinstance(rows, list) or not all(
        isinstance(r, list) and r and all(isinstance(v, int | float) for v in r) for r in rows
    ):
        raise InputFileError(
            path,
            "expected a JSON list of joint vectors [rad] (one list of numbers per image) or an exocal.poses/1 file",
        )
    return [np.asarray(r, dtype=np.float64) for r in rows], robot, names


class FolderCamera:
    """Yields the folder's images in order; :attr:`last_joints_rad` is the measured joints of the last one."""

    def __init__(self, folder: str | Path, joints: bool = True) -> None:
        """``joints``: the folder must hold joints.json (an import records them; a preview only looks)."""
        import cv2

        self._cv2 = cv2
        self.folder = Path(folder)
        self.name = f"folder:{self.folder}"
        if not self.folder.is_dir():
            raise CameraError(f"camera '{self.name}': {self.folder} is not a folder")
        self.images = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.images:
            raise CameraError(f"camera '{self.name}': no images ({', '.join(IMAGE_SUFFIXES)}) in {self.folder}")
        joints_path = self.folder / JOINTS_FILE
        if not joints:  # not even a joints.json there: a preview shows images
            self.joints: list[Array] = []
            self.joints_path, self.robot, self.joint_names = joints_path, None, None
        elif not joints_path.is_file():
            raise CameraError(
                f"camera '{self.name}': missing {joints_path} (one measured joint vector per image, "
                "a JSON list of lists or an exocal.poses/1 file)"
            )
        else:
            self.joints_path = joints_path
            self.joints, self.robot, self.joint_names = load_joints_file(joints_path)
        if self.joints and len(self.joints) != len(self.images):
            raise InputFileError(
                joints_path, f"has {len(self.joints)} joint vectors but the folder has {len(self.images)} images"
            )
        first = self._load(0)
        self._size = (int(first.shape[1]), int(first.shape[0]))
        self._next = 0
        self.last_joints_rad: Array | None = None
        self.last_image: Path | None = None

    def in_model_order(self, model: RobotModel) -> None:
        """Put each joint vector in ``model``'s joint order, by the pose list's joint names (a plain list of lists
        is taken in the model's order as it is)."""
        if self.joint_names is None:
            return
        try:
            ordered = kinematics.in_model_order([q.tolist() for q in self.joints], self.joint_names, model)
        except ExocalError as exc:
            raise InputFileError(self.joints_path, str(exc)) from None
        self.joints = [np.asarray(q, dtype=np.float64) for q in ordered]

    def __len__(self) -> int:
        return len(self.images)

    @property
    def image_size(self) -> tuple[int, int]:
        return self._size

    def intrinsics_hint(self) -> CameraIntrinsics | None:
        return None

    def _load(self, i: int) -> np.ndarray:
        img = self._cv2.imread(str(self.images[i]), IMREAD_FLAGS)
        if img is None:
            raise InputFileError(self.images[i], "cannot be read as an image")
        return img

    def seek(self, index: int) -> None:
        """The next :meth:`grab` returns image ``index`` (0-based, sorted order)."""
        self._next = index

    def grab(self) -> np.ndarray:
        if self._next >= len(self.images):
            raise SourceEndedError(f"camera '{self.name}': all {len(self.images)} images were used")
        img = self._load(self._next)
        if (img.shape[1], img.shape[0]) != self._size:
            raise InputFileError(
                self.images[self._next], f"is {img.shape[1]}x{img.shape[0]}, the first image is {self._size}"
            )
        self.last_joints_rad = self.joints[self._next] if self.joints else None
        self.last_image = self.images[self._next]
        self._next += 1
        return img

    def close(self) -> None:
        pass
