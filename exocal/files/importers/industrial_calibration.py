"""ros-industrial/industrial_calibration's extrinsic hand-eye data (``cal_data.yaml``) to a capture folder.

What its files mean (examples/extrinsic_hand_eye.cpp upstream):

* ``data``: a list of ``{image, pose}`` paths relative to the yaml's folder, one per observation.
* pose YAMLs: ``x y z qx qy qz qw`` (metres, unit quaternion): the robot wrist (tool flange) pose in
  the robot base. With ``static_camera: true`` it is the pose of the target mount (``to_target_mount``;
  the camera mount is the base): exocal ``eye_to_hand`` with ``T_hand_in_world`` = the pose. With
  ``static_camera: false`` it is the camera mount (``to_camera_mount``, the target sits in the base):
  ``eye_in_hand``, again ``T_hand_in_world`` = the pose.
* ``intrinsics``: ``fx fy cx cy`` of a pinhole camera on undistorted images. No distortion is given,
  so ``camera.dist`` is written as ``null`` ("not given": the solve decides; with K fixed it uses
  zeros), not as zeros that would claim a measured distortion-free lens.
* ``target_finder``: ``CharucoGridTargetFinder`` (``rows``, ``cols``, ``chessboard_dim``,
  ``aruco_marker_dim``, ``dictionary`` as OpenCV's enum number, 10 = DICT_6X6_250; OpenCV's
  ``CharucoBoard(cols, rows, ...)``, ids 0..N-1) becomes a ChArUco BoardSpec (SPEC section 3);
  ``ArucoGridTargetFinder`` (``rows``, ``cols``, ``aruco_marker_dim``, ``marker_gap``, ``dictionary``;
  OpenCV's ``GridBoard(cols, rows, ...)``, ids 0..N-1) a grid BoardSpec. Other finders (the
  modified circle grid) have no exocal board: refused with the supported list.
* The initial guesses, ``homography_threshold`` and the intrinsic-calibration fields are not needed
  by exocal and are ignored.

ChArUco boards with an even number of rows made by industrial_calibration (OpenCV before 4.6) use
OpenCV's legacy layout: such boards get ``legacy_pattern: true`` (odd row counts look the same either way).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from exocal.errors import InputFileError
from exocal.files.importers.pose_files import load_yaml_text, parse_pose, read_pose_data
from exocal.files.importers.staging import ImportFrame, ImportResult, frame_record, scan_images, write_capture
from exocal.schema import BoardSpec, CameraIntrinsics

SUPPORTED_FINDERS = ("CharucoGridTargetFinder", "ArucoGridTargetFinder")
YAML_NAME = "cal_data.yaml"


def dictionary_name(code: Any, where: Path) -> str:
    """OpenCV's predefined-dictionary enum number (e.g. 10) -> its name (DICT_6X6_250)."""
    import cv2

    names = {int(getattr(cv2.aruco, n)): n for n in dir(cv2.aruco) if n.startswith("DICT_")}
    if isinstance(code, str) and code.startswith("DICT_"):
        return code
    try:
        return names[int(code)]
    except (KeyError, TypeError, ValueError):
        raise InputFileError(
            where, f"field 'target_finder.dictionary': {code!r} is not an OpenCV dictionary number (0..{max(names)})"
        ) from None


def board_from_finder(finder: Any, where: Path) -> dict[str, Any]:
    """A BoardSpec (as a dict) from an industrial_calibration ``target_finder`` block."""
    if not isinstance(finder, dict) or "type" not in finder:
        raise InputFileError(where, "field 'target_finder': expected a mapping with 'type'")
    kind = finder["type"]

    def get(key: str) -> Any:
        if key not in finder:
            raise InputFileError(where, f"field 'target_finder.{key}': missing (needed by {kind})")
        return finder[key]

    if kind == "CharucoGridTargetFinder":
        rows, cols = int(get("rows")), int(get("cols"))
        board: dict[str, Any] = {
            "kind": "charuco",
            "name": f"industrial-calibration-charuco-{cols}x{rows}",
            "dictionary": dictionary_name(get("dictionary"), where),
            "squares_x": cols,
            "squares_y": rows,
            "square_length_m": float(get("chessboard_dim")),
            "marker_length_m": float(get("aruco_marker_dim")),
        }
        if rows % 2 == 0:
            board["legacy_pattern"] = True
        return board
    if kind == "ArucoGridTargetFinder":
        rows, cols = int(get("rows")), int(get("cols"))
        return {
            "kind": "grid",
            "name": f"industrial-calibration-aruco-{cols}x{rows}",
            "dictionary": dictionary_name(get("dictionary"), where),
            "markers_x": cols,
            "markers_y": rows,
            "marker_length_m": float(get("aruco_marker_dim")),
            "marker_separation_m": float(get("marker_gap")),
            "ids": list(range(rows * cols)),
        }
    raise InputFileError(
        where,
        f"field 'target_finder.type': {kind} has no exocal board; supported: {', '.join(SUPPORTED_FINDERS)}",
    )


def camera_matrix(intr: Any, where: Path) -> list[list[float]]:
    if not isinstance(intr, dict) or not all(k in intr for k in ("fx", "fy", "cx", "cy")):
        raise InputFileError(where, "field 'intrinsics': expected fx, fy, cx, cy")
    fx, fy, cx, cy = (float(intr[k]) for k in ("fx", "fy", "cx", "cy"))
    return [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]


def _yaml_path(source: Path) -> Path:
    path = source / YAML_NAME if source.is_dir() else source
    if not path.is_file():
        raise InputFileError(path, f"not found (expected industrial_calibration's {YAML_NAME} or its folder)")
    return path


def import_industrial_calibration(
    source: Path,
    out: Path,
    link: bool = False,
    board: BoardSpec | None = None,
    intrinsics: CameraIntrinsics | None = None,
    progress: Callable[[int], None] | None = None,
) -> ImportResult:
    """``cal_data.yaml`` (or its folder) to a capture folder at ``out``; ``board``/``intrinsics`` override."""
    path = _yaml_path(Path(source))
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"cannot read: {exc}") from exc
    cfg = load_yaml_text(text, path)
    if not isinstance(cfg, dict):
        raise InputFileError(path, "expected a mapping with data, target_finder, intrinsics, static_camera")
    data = cfg.get("data")
    if not isinstance(data, list) or not data:
        raise InputFileError(path, "field 'data': expected a list of {image, pose} entries")
    if "static_camera" not in cfg or not isinstance(cfg["static_camera"], bool):
        raise InputFileError(path, "field 'static_camera': expected true (eye-to-hand) or false (eye-in-hand)")
    mode = "eye_to_hand" if cfg["static_camera"] else "eye_in_hand"
    board_data: Any = board.model_dump(mode="json") if board is not None else None
    if board_data is None:
        board_data = board_from_finder(cfg.get("target_finder"), path)
    K = intrinsics.K if intrinsics is not None else camera_matrix(cfg.get("intrinsics"), path)
    dist = intrinsics.dist if intrinsics is not None else None

    root = path.parent
    frames: list[ImportFrame] = []
    for i, entry in enumerate(data):
        if not isinstance(entry, dict) or "image" not in entry or "pose" not in entry:
            raise InputFileError(path, f"field 'data.{i}': expected both 'image' and 'pose'")
        image, pose_file = root / str(entry["image"]), root / str(entry["pose"])
        if not image.is_file():
            raise InputFileError(image, f"image file not found (data.{i}.image in {path.name})")
        pose = parse_pose(read_pose_data(pose_file), pose_file)
        if pose.T_hand_in_world is None:
            raise InputFileError(pose_file, "expected x, y, z, qx, qy, qz, qw")
        frames.append(ImportFrame(image, pose, pose_file))
    size, warnings = scan_images([f.image for f in frames])
    if intrinsics is not None and tuple(intrinsics.image_size) != size:
        raise InputFileError(
            path,
            f"the intrinsics are for {intrinsics.image_size[0]}x{intrinsics.image_size[1]} images, "
            f"the images are {size[0]}x{size[1]}",
        )
    manifest = {
        "format": "exocal.capture/1",
        "mode": mode,
        "board": board_data,
        "camera": {"name": "camera", "image_size": list(size), "K": K, "dist": dist},
        "frames": [frame_record(k, f) for k, f in enumerate(frames)],
        "imported_from": {"format": "industrial-calibration", "source": str(path.resolve())},
    }
    m = write_capture(out, manifest, frames, path, link, progress)
    return ImportResult(out, m, warnings)
