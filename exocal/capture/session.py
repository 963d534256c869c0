"""A capture folder being written (docs/formats.md), one frame at a time, crash-safe.

Each frame is written as ``frames/NNN.png`` (NNN = pose index) through a temp file and a
rename, then the whole ``capture.json`` is rewritten atomically, so an interrupted run
keeps every frame it recorded and never leaves a half-written file. Resuming reads the
manifest back: poses already in it are skipped; a re-captured pose replaces its record.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import ExocalError, InputFileError
from exocal.geometry import kinematics
from exocal.schema import BoardSpec, CameraInfo, CaptureManifest, FrameRecord, Mode, RobotInfo
from exocal.schema import json_io as io
from exocal.vision import detect

MANIFEST = "capture.json"
FRAMES_DIR = "frames"
_FRAME_RE = re.compile(r"^frames/(\d+)\.png$")


@dataclass(frozen=True)
class FrameNote:
    """What the board check found in a recorded frame."""

    index: int
    image: str
    n_markers: int
    marker_px: float | None
    miss: str | None  # describe_miss text when no marker of the board was found


def frame_index(image: str) -> int | None:
    m = _FRAME_RE.match(image)
    return int(m.group(1)) if m else None


def check_output(out_dir: Path, resume: bool) -> CaptureManifest | None:
    """The manifest to resume (or None to start fresh); refuses to overwrite an existing capture."""
    manifest = out_dir / MANIFEST
    if out_dir.exists() and not out_dir.is_dir():
        raise InputFileError(out_dir, "exists and is not a folder; `out_dir` needs a capture folder")
    if manifest.exists():
        if not resume:
            raise ExocalError(
                f"{out_dir} already holds a capture ({MANIFEST}); pass `resume` to continue it, "
                "or choose another `out_dir`"
            )
        return io.load_model(CaptureManifest, manifest)
    if not resume and out_dir.is_dir() and any(out_dir.iterdir()):
        raise ExocalError(f"{out_dir} is not empty and has no {MANIFEST}; choose an empty or new `out_dir` folder")
    return None


class CaptureSession:
    def __init__(
        self,
        out_dir: Path,
        board_ref: str | BoardSpec,
        board: BoardSpec,
        mode: Mode,
        camera_name: str,
        image_size: tuple[int, int],
        model: kinematics.RobotModel,
        intrinsics_K: list[list[float]] | None = None,
        intrinsics_dist: list[float] | None = None,
        existing: CaptureManifest | None = None,
        robot_fields: dict[str, Any] | None = None,
        warn: Callable[[str], None] | None = None,
    ) -> None:
        self.out_dir = Path(out_dir)
        self.board = board
        self.model = model
        self.warn = warn or (lambda _m: None)
        if existing is not None:
            self._check_resume(existing, board_ref, board, mode, image_size, model)
            self.manifest = existing
        else:
            self.manifest = CaptureManifest(
                format="exocal.capture/1",
                mode=mode,
                board=board_ref,
                camera=CameraInfo(name=camera_name, image_size=image_size, K=intrinsics_K, dist=intrinsics_dist),
                robot=RobotInfo(model=model.name, joint_names=list(model.joint_names), **(robot_fields or {})),
                frames=[],
            )

    def _check_resume(
        self,
        m: CaptureManifest,
        board_ref: str | BoardSpec,
        board: BoardSpec,
        mode: Mode,
        image_size: tuple[int, int],
        model: kinematics.RobotModel,
    ) -> None:
        where = self.out_dir / MANIFEST
        from exocal import boards

        if m.mode != mode:
            raise InputFileError(where, f"was captured in mode {m.mode}, not `mode` {mode}")
        if boards.load_board(m.board) != board:
            raise InputFileError(
                where,
                f"was captured with board {m.board if isinstance(m.board, str) else m.board.name}, not {board_ref}",
            )
        if tuple(m.camera.image_size) != tuple(image_size):
            raise InputFileError(where, f"has {m.camera.image_size} images but the camera gives {list(image_size)}")
        if m.robot is not None and m.robot.model != model.name:
            raise InputFileError(where, f"was captured with robot {m.robot.model}, not {model.name}")

    @property
    def captured(self) -> set[int]:
        """Pose indices already recorded."""
        return {i for f in self.manifest.frames if (i := frame_index(f.image)) is not None}

    def next_free_index(self) -> int:
        return max(self.captured, default=-1) + 1

    def record(
        self, index: int, frame_bgr: np.ndarray, q_rad: ArrayLike, T_hand_in_world: ArrayLike | None = None
    ) -> FrameNote:
        """Write frame ``index`` (H, W, 3) BGR with measured joints (n,) [rad] and rewrite the manifest.

        ``T_hand_in_world`` (4, 4) [m], when given (e.g. from TF), is recorded instead of the model's FK.
        """
        import cv2

        q = kinematics.check_joint_count(self.model, q_rad, f"measured joints of frame {index}")
        T_hand = self.model.T_hand_in_world(q) if T_hand_in_world is None else np.asarray(T_hand_in_world, np.float64)
        w, h = self.manifest.camera.image_size
        if frame_bgr.shape[:2] != (h, w):
            raise ExocalError(f"frame {index}: camera gave {frame_bgr.shape[1]}x{frame_bgr.shape[0]}, expected {w}x{h}")
        obs, det = detect.detect_board(frame_bgr, self.board)
        n_markers = obs.n_markers
        miss = None if n_markers else detect.describe_miss(det, self.board)
        image = f"{FRAMES_DIR}/{index:03d}.png"

        def write(tmp: Path) -> None:
            if not cv2.imwrite(str(tmp), frame_bgr):
                raise ExocalError(f"could not write {tmp}")

        io.atomic_write_with(self.out_dir / image, write)
        rec = FrameRecord(
            image=image,
            T_hand_in_world=T_hand.tolist(),
            joint_positions=q.tolist(),
            stamp=datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ"),
        )
        frames = [f for f in self.manifest.frames if f.image != image] + [rec]
        frames.sort(key=lambda f: (frame_index(f.image) is None, frame_index(f.image) or 0, f.image))
        self.manifest = self.manifest.model_copy(update={"frames": frames})
        io.save_model(self.manifest, self.out_dir / MANIFEST)
        return FrameNote(index, image, n_markers, obs.marker_px, miss)
