"""A folder of images with one robot pose file each (matched by file stem) to a capture folder.

``img_07.png`` pairs with ``img_07.json`` / ``.yaml`` / ``.yml`` / ``.txt`` (in the same folder or in
``poses_dir``); the pose layouts are those of :mod:`exocal.files.importers.pose_files`. Frames are
ordered by stem, numbers compared as numbers (``2`` before ``10``). Every image needs exactly one pose
file and every pose file an image: a mismatch is an error that names the first unpaired file.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exocal.errors import ExocalError, InputFileError
from exocal.files.capture_folder import IMAGE_SUFFIXES
from exocal.files.importers.pose_files import POSE_SUFFIXES, parse_pose, read_pose_data
from exocal.files.importers.staging import ImportFrame, ImportResult, frame_record, scan_images, write_capture
from exocal.schema import BoardSpec, CameraIntrinsics

MODES = ("eye_to_hand", "eye_in_hand")


@dataclass(frozen=True)
class PosesFolderOptions:
    mode: str
    board: str | BoardSpec  # a preset name or a spec
    intrinsics: CameraIntrinsics | None = None
    poses_dir: Path | None = None  # default: the image folder
    pose_format: str = "auto"
    quat_order: str | None = None
    robot: str | None = None  # robot model name, needed for joint positions
    position_scale: float = 1.0  # 0.001 when the files hold millimetres
    ignore: tuple[Path, ...] = ()  # files in the folders that are not frames (e.g. the intrinsics file)


def natural_key(path: Path) -> list[Any]:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", path.stem)]


def _by_stem(folder: Path, suffixes: tuple[str, ...], ignore: set[Path]) -> dict[str, list[Path]]:
    out: dict[str, list[Path]] = {}
    for p in folder.iterdir():
        if p.is_file() and p.suffix.lower() in suffixes and p.resolve() not in ignore and p.name != "capture.json":
            out.setdefault(p.stem, []).append(p)
    return out


def pair_files(images_dir: Path, poses_dir: Path, ignore: set[Path]) -> list[tuple[Path, Path]]:
    """(image, pose file) pairs by stem, in natural order; errors name the first unpaired file."""
    if not images_dir.is_dir():
        raise InputFileError(images_dir, "image folder not found")
    if not poses_dir.is_dir():
        raise InputFileError(poses_dir, "pose folder not found")
    images = _by_stem(images_dir, IMAGE_SUFFIXES, ignore)
    poses = _by_stem(poses_dir, POSE_SUFFIXES, ignore)
    if not images:
        raise InputFileError(images_dir, f"no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
    for group in (images, poses):
        for stem, files in group.items():
            if len(files) > 1:
                names = ", ".join(sorted(p.name for p in files))
                raise InputFileError(files[0].parent, f"several files for frame '{stem}' ({names}): keep one")
    no_pose = sorted((images[s][0] for s in images if s not in poses), key=natural_key)
    no_image = sorted((poses[s][0] for s in poses if s not in images), key=natural_key)
    if no_pose:
        raise InputFileError(
            no_pose[0],
            f"no pose file for this image ({len(images)} images, {len(poses)} pose files; {len(no_pose)} image(s) "
            f"without a pose): expected {no_pose[0].stem}{'|'.join(POSE_SUFFIXES)} in {poses_dir}",
        )
    if no_image:
        raise InputFileError(
            no_image[0],
            f"no image for this pose file ({len(images)} images, {len(poses)} pose files; {len(no_image)} pose "
            f"file(s) without an image): expected {no_image[0].stem} with one of {', '.join(IMAGE_SUFFIXES)}",
        )
    return [(images[s][0], poses[s][0]) for s in sorted(images, key=lambda s: natural_key(Path(s)))]


def import_poses_folder(
    source: Path,
    out: Path,
    options: PosesFolderOptions,
    link: bool = False,
    progress: Callable[[int], None] | None = None,
) -> ImportResult:
    """Images + pose files in ``source`` (poses in ``options.poses_dir`` if given) to a capture at ``out``."""
    source = Path(source)
    if options.mode not in MODES:
        raise ExocalError(f"`mode` '{options.mode}': expected one of {', '.join(MODES)}")
    pairs = pair_files(source, Path(options.poses_dir or source), {p.resolve() for p in options.ignore})
    frames: list[ImportFrame] = []
    for image, pose_file in pairs:
        pose = parse_pose(
            read_pose_data(pose_file), pose_file, options.pose_format, options.quat_order, options.position_scale
        )
        if pose.joint_positions is not None and options.robot is None:
            raise InputFileError(
                pose_file, "holds joint positions: name the robot model, `robot` (e.g. panda), to compute FK"
            )
        frames.append(ImportFrame(image, pose, pose_file))
    size, warnings = scan_images([f.image for f in frames])
    intr = options.intrinsics
    if intr is not None and tuple(intr.image_size) != size:
        raise InputFileError(
            pairs[0][0],
            f"image is {size[0]}x{size[1]} but the intrinsics are for {intr.image_size[0]}x{intr.image_size[1]}",
        )
    board = options.board if isinstance(options.board, str) else options.board.model_dump(mode="json")
    manifest: dict[str, Any] = {
        "format": "exocal.capture/1",
        "mode": options.mode,
        "board": board,
        "camera": {
            "name": "camera",
            "image_size": list(size),
            "K": None if intr is None else intr.K,
            "dist": None if intr is None else intr.dist,
        },
        "frames": [frame_record(k, f) for k, f in enumerate(frames)],
        "imported_from": {"format": "poses-folder", "source": str(source.resolve())},
    }
    if options.robot is not None:
        manifest["robot"] = {"model": options.robot}
    m = write_capture(out, manifest, frames, source, link, progress)
    return ImportResult(out, m, warnings)
