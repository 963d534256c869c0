"""Loading a capture folder (docs/formats.md): manifest, board, robot poses, images."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from exocal import boards
from exocal.errors import InputFileError
from exocal.files import frame_prefetch, png_fast
from exocal.geometry import kinematics
from exocal.geometry.kinematics import RobotModel
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec, CalibrationResult, CaptureManifest, GroundTruth
from exocal.schema.json_io import load_model

#: Image files read from folders, by suffix (lower case).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
#: How exocal reads frames: colour, and NOT turned by a JPEG's EXIF orientation tag (cv2.imread's default
#: turns it), so pixels are the ones the camera delivered and corners match the recorded robot pose.
IMREAD_FLAGS = cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION
#: What says the frames' size, by default (:attr:`Capture.size_source`).
CAPTURE_SIZE = "capture.json camera.image_size"


@dataclass(frozen=True)
class Capture:
    folder: Path
    manifest: CaptureManifest
    board: BoardSpec
    image_paths: list[Path]
    T_hand_in_world: list[Array]  # per frame (4, 4)
    ground_truth: GroundTruth | None
    size_source: str = CAPTURE_SIZE  # what says the frames' size (named when one differs)

    @property
    def manifest_path(self) -> Path:
        return self.folder / "capture.json"

    def image_names(self) -> list[str]:
        return [f.image for f in self.manifest.frames]


def image_digests(paths: Sequence[Path]) -> list[str | None]:
    """SHA-256 (hex) of each image file, None where it cannot be read: which frames two captures share."""
    out: list[str | None] = []
    for p in paths:
        h = hashlib.sha256()
        try:
            with open(p, "rb") as f:  # in blocks: hashlib.file_digest is Python >= 3.11 only
                while block := f.read(1 << 20):
                    h.update(block)
        except OSError:
            out.append(None)
            continue
        out.append(h.hexdigest())
    return out


def load_capture(folder: Path | str, robot: RobotModel | None = None) -> Capture:
    """Validate everything that can be checked without reading pixels; errors name the file/field."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputFileError(folder, "capture folder not found (expected a folder holding capture.json and frames/)")
    mpath = folder / "capture.json"
    manifest = load_model(CaptureManifest, mpath)
    try:  # a preset name, a BoardSpec path, or an inline BoardSpec (whose ids are checked here too)
        board = boards.load_board(manifest.board)
    except Exception as exc:
        raise InputFileError(mpath, f"field 'board': {exc}") from exc
    if not manifest.frames:
        raise InputFileError(mpath, "field 'frames': expected at least 3 frames, got none")
    Ts: list[Array] = []
    paths: list[Path] = []
    for i, fr in enumerate(manifest.frames):
        p = folder / fr.image
        if not p.is_file():
            raise InputFileError(
                mpath,
                f"field 'frames.{i}.image': image file {p} not found (restore it, or take frame {i} out of frames)",
            )
        paths.append(p)
        if fr.T_hand_in_world is not None:
            Ts.append(np.asarray(fr.T_hand_in_world, dtype=np.float64))
            continue
        if fr.joint_positions is None:
            raise InputFileError(mpath, f"field 'frames.{i}': expected T_hand_in_world or joint_positions, got neither")
        model = robot or _robot_for(manifest, mpath)
        try:
            Ts.append(model.T_hand_in_world(kinematics.check_joint_count(model, fr.joint_positions)))
        except Exception as exc:
            raise InputFileError(mpath, f"field 'frames.{i}.joint_positions': {exc}") from exc
    check_reach(Ts, mpath)
    gt_path = folder / "ground_truth.json"
    gt = load_model(GroundTruth, gt_path) if gt_path.is_file() else None
    return Capture(folder, manifest, board, paths, Ts, gt)


#: A hand this far from the arm's base [m] is a pose in millimetres (an arm reaches about a metre, one on a linear
#: track some metres; in millimetres the hand is hundreds of "metres" away).
MAX_REACH_M = 50.0


def _m(v: float) -> str:
    return f"{v:.0f}" if v >= 100 else f"{v:.3g}"


def check_reach(T_hand_in_world: Sequence[Array], where: Path) -> None:
    """Refuse robot poses (F, 4, 4) [m] whose hand is beyond MAX_REACH_M: all of them (the capture's poses in
    millimetres) or a few (those frames' poses), naming them."""
    reach = [float(np.linalg.norm(np.asarray(T)[:3, 3])) for T in T_hand_in_world]
    far = [i for i, r in enumerate(reach) if r > MAX_REACH_M]
    if not far:
        return
    units = (
        "expected metres, an arm reaches a metre or a few (millimetres given? "
        "`exocal import poses-folder --position-units mm` converts them)"
    )
    if len(far) > len(reach) // 2:
        raise InputFileError(
            where, f"the robot poses put the hand {_m(min(reach))}-{_m(max(reach))} m from the base: {units}"
        )
    shown = ", ".join(f"frames.{i} ({_m(reach[i])} m)" for i in far[:5]) + (" ..." if len(far) > 5 else "")
    near = float(np.median([r for r in reach if r <= MAX_REACH_M]))
    raise InputFileError(
        where, f"T_hand_in_world of {shown} is beyond {MAX_REACH_M:g} m (the others: {near:.2f} m): {units}"
    )


def _robot_for(manifest: CaptureManifest, mpath: Path) -> RobotModel:
    if manifest.robot is None:
        raise InputFileError(
            mpath, "field 'robot': frames give only joint_positions, so the robot model is needed (e.g. \"panda\")"
        )
    if manifest.robot.description is not None and manifest.robot.model not in kinematics.ROBOT_MODELS:
        raise InputFileError(
            mpath,
            f"field 'robot.description': the FK of {manifest.robot.model} comes from the robot description "
            f"{manifest.robot.description}; load it (exocal.sim.description.DescriptionArm) and pass it as robot",
        )
    try:
        return kinematics.get_robot_model(manifest.robot.model)
    except Exception as exc:
        raise InputFileError(mpath, f"field 'robot.model': {exc}") from exc


def read_image(path: Path, expected_size: tuple[int, int], size_source: str = CAPTURE_SIZE) -> np.ndarray:
    """BGR image; refuses unreadable files and a size other than ``expected_size`` (``size_source`` says it)."""
    img = _read_png(path)
    if img is not None:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR if img.ndim == 2 else cv2.COLOR_RGB2BGR)
    else:
        img = cv2.imread(str(path), IMREAD_FLAGS)
    return _checked(path, img, expected_size, size_source)


def read_gray(path: Path, expected_size: tuple[int, int], size_source: str = CAPTURE_SIZE) -> np.ndarray:
    """(H, W) grey image, the pixels ``to_gray(read_image(path))`` gives (detection reads only these).

    A simple PNG (:mod:`exocal.files.png_fast`) skips the colour image: its grey comes from the RGB
    pixels with the same OpenCV conversion, so the values are identical. A frame that
    :mod:`exocal.files.frame_prefetch` inflated ahead (with png_fast's own inflate) is taken from it.
    """
    inflated = frame_prefetch.take(path)
    img = png_fast.pixels(inflated) if inflated is not None else _read_png(path)
    if img is None:
        return cv2.cvtColor(read_image(path, expected_size, size_source), cv2.COLOR_BGR2GRAY)
    gray = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    return _checked(path, gray, expected_size, size_source)


def _read_png(path: Path) -> np.ndarray | None:
    if Path(path).suffix.lower() != ".png":
        return None
    try:
        return png_fast.read_png(path)
    except OSError:  # missing or unreadable: OpenCV's path reports it
        return None


def _checked(path: Path, img: np.ndarray | None, expected_size: tuple[int, int], size_source: str) -> np.ndarray:
    if img is None:
        raise InputFileError(path, "cannot read image (missing, truncated or not an image)")
    h, w = img.shape[:2]
    if (w, h) != tuple(expected_size):
        raise InputFileError(path, f"image is {w}x{h} but {size_source} says {expected_size[0]}x{expected_size[1]}")
    return img


def iter_images(cap: Capture) -> Iterator[np.ndarray]:
    """The capture's BGR frames in order, read one at a time (each checked like :func:`read_image`)."""
    size = (int(cap.manifest.camera.image_size[0]), int(cap.manifest.camera.image_size[1]))
    for path in cap.image_paths:
        yield read_image(path, size, cap.size_source)


def image_folder_capture(folder: Path, cal: CalibrationResult) -> Capture:
    """Held-out frames of a static scene: a folder of images (or its frames/ subfolder)."""
    src = folder / "frames" if (folder / "frames").is_dir() else folder
    if not src.is_dir():
        raise InputFileError(folder, "held-out folder not found (expected images or a capture folder)")
    paths = sorted(p for p in src.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not paths:
        raise InputFileError(src, f"no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
    eye = np.eye(4)
    manifest = CaptureManifest.model_validate(
        {
            "format": "exocal.capture/1",
            "mode": "eye_to_hand",
            "board": cal.board,
            "camera": {"image_size": list(cal.image_size)},
            "frames": [{"image": str(p.relative_to(folder)), "T_hand_in_world": eye.tolist()} for p in paths],
        }
    )
    return Capture(folder, manifest, cal.board, paths, [eye] * len(paths), None, "the verified result's image_size")
