"""Writing an imported capture folder: check the output first, build it in a temp folder, rename.

Images are copied byte for byte (or symlinked); they are never decoded and re-encoded. EXIF
orientation tags are reported, not applied: exocal reads pixels as the camera delivered them
(``cv2.IMREAD_IGNORE_ORIENTATION``), which is how the robot-pose pairing was recorded.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from exocal import boards
from exocal.errors import ExocalError, InputFileError
from exocal.files.importers.pose_files import Pose
from exocal.geometry import kinematics
from exocal.schema import CaptureManifest
from exocal.schema.json_io import atomic_write_text, validation_message

#: EXIF tag 0x0112 values other than 1 (normal) rotate or mirror the stored pixels on display.
EXIF_ORIENTATION_TAG = 0x0112
_EXIF_NAMES = {
    2: "mirrored",
    3: "rotated 180 deg",
    4: "mirrored vertically",
    5: "transposed",
    6: "rotated 90 deg clockwise",
    7: "transversed",
    8: "rotated 90 deg counter-clockwise",
}


@dataclass(frozen=True)
class ImportFrame:
    image: Path  # source image
    pose: Pose
    source_pose: Path | None = None  # the file the pose came from (recorded in capture.json)


@dataclass
class ImportResult:
    out: Path
    manifest: CaptureManifest
    warnings: list[str] = field(default_factory=list)

    @property
    def n_frames(self) -> int:
        return len(self.manifest.frames)


def check_out(out: Path) -> None:
    """Refuse an output that exists (a non-empty folder or a file): nothing is overwritten."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        what = "a file" if not out.is_dir() else "a non-empty folder"
        raise ExocalError(f"output {out} already exists and is {what}: choose a new folder (nothing was written)")


def image_info(path: Path) -> tuple[tuple[int, int], int]:
    """((width, height) [px] as stored, EXIF orientation 1..8) from the file header."""
    from PIL import Image, UnidentifiedImageError

    if not path.is_file():
        raise InputFileError(path, "image file not found")
    try:
        with Image.open(path) as im:
            size = (int(im.size[0]), int(im.size[1]))
            orientation = int(im.getexif().get(EXIF_ORIENTATION_TAG, 1) or 1)
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise InputFileError(path, f"cannot read image (not an image, or truncated): {exc}") from exc
    return size, orientation


def scan_images(paths: Sequence[Path]) -> tuple[tuple[int, int], list[str]]:
    """The common image size of all frames, and warnings for EXIF-rotated images."""
    if not paths:
        raise ExocalError("no frames to import")
    size0: tuple[int, int] | None = None
    rotated: list[tuple[Path, int]] = []
    for p in paths:
        size, orientation = image_info(p)
        if size0 is None:
            size0 = size
        elif size != size0:
            raise InputFileError(
                p, f"image is {size[0]}x{size[1]} but {paths[0].name} is {size0[0]}x{size0[1]}: one camera expected"
            )
        if orientation != 1:
            rotated.append((p, orientation))
    assert size0 is not None  # paths is not empty
    warnings = []
    if rotated:
        p, o = rotated[0]
        warnings.append(
            f"{len(rotated)} image(s) carry an EXIF orientation tag (e.g. {p.name}: {_EXIF_NAMES.get(o, o)}); "
            f"exocal ignores it and uses the pixels as the camera delivered them ({size0[0]}x{size0[1]}), "
            "as stored: image viewers show these images turned"
        )
    return size0, warnings


def frame_record(k: int, f: ImportFrame) -> dict[str, Any]:
    rec: dict[str, Any] = {"image": f"frames/{k:03d}{f.image.suffix.lower()}", "source_image": str(f.image)}
    if f.pose.T_hand_in_world is not None:
        rec["T_hand_in_world"] = f.pose.T_hand_in_world.tolist()
    if f.pose.joint_positions is not None:
        rec["joint_positions"] = f.pose.joint_positions.tolist()
    if f.source_pose is not None:
        rec["source_pose"] = str(f.source_pose)
    return rec


def validate_manifest(data: dict[str, Any], source: Path) -> CaptureManifest:
    """The manifest as solve will load it: schema, board, joint counts; errors name ``source``."""
    try:
        manifest = CaptureManifest.model_validate(data)
    except ValidationError as exc:
        raise InputFileError(source, f"cannot make a valid capture.json: {validation_message(exc)}") from exc
    try:
        boards.load_board(manifest.board)
    except ExocalError as exc:
        raise InputFileError(source, f"board: {exc}") from exc
    if any(f.T_hand_in_world is None for f in manifest.frames):
        if manifest.robot is None:
            raise InputFileError(source, "poses are joint positions: the robot model is needed, `robot` (e.g. panda)")
        model = kinematics.get_robot_model(manifest.robot.model)
        for f in manifest.frames:
            if f.joint_positions is not None:
                try:
                    kinematics.check_joint_count(model, f.joint_positions)
                except ExocalError as exc:
                    raise InputFileError(source, f"{f.image}: {exc}") from exc
    return manifest


def write_capture(
    out: Path,
    data: dict[str, Any],
    frames: Sequence[ImportFrame],
    source: Path,
    link: bool = False,
    progress: Callable[[int], None] | None = None,
) -> CaptureManifest:
    """Validate, then build ``out`` in a temp folder beside it and rename it into place."""
    check_out(out)
    manifest = validate_manifest(data, source)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".importing", dir=out.parent))
    try:
        (tmp / "frames").mkdir()
        for k, (f, rec) in enumerate(zip(frames, data["frames"], strict=True)):
            dst = tmp / rec["image"]
            if link:
                os.symlink(f.image.resolve(), dst)
            else:
                shutil.copyfile(f.image, dst)
            if progress is not None:
                progress(k)
        atomic_write_text(tmp / "capture.json", json.dumps(data, indent=2) + "\n")
        check_out(out)  # still free?
        if out.exists():
            out.rmdir()  # an empty folder is replaced
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return manifest
