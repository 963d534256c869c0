"""The three ways to fill a capture folder: drive the poses, follow a hand-moved arm, import a folder.

At each pose the frame is grabbed first (a fresh one, taken after the arm settled) and
the measured joints are read right after it, while the arm holds still.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from exocal.camera.base import Camera
from exocal.camera.folder_camera import FolderCamera
from exocal.capture.session import CaptureSession, FrameNote
from exocal.errors import ExocalError
from exocal.geometry.se3 import Array
from exocal.robot.base import fresh_state
from exocal.robot.driver import INPUT_ENDED, DriveOutcome, PoseDriver, Prompt, SettleReport

#: A hand pose source other than FK: (the frame's wall-clock time [Unix s], label) -> T_hand_in_world (4, 4) [m].
HandPose = Callable[[float, str], Array]

#: Warn when the median marker edge is smaller than this [px] (detection gets unreliable).
MIN_MARKER_PX = 20.0


def describe_note(note: FrameNote) -> tuple[str, str | None]:
    """(info line, warning or None) for a recorded frame."""
    if note.miss is not None:
        return f"{note.image}: board not detected", f"{note.image}: {note.miss}"
    px = note.marker_px or 0.0
    info = f"{note.image}: {note.n_markers} markers, median marker edge {px:.0f} px"
    warn = None
    if px < MIN_MARKER_PX:
        warn = f"{note.image}: markers are only {px:.0f} px (< {MIN_MARKER_PX:.0f} px); move the board closer"
    return info, warn


def capture_driven(
    driver: PoseDriver,
    camera: Camera,
    session: CaptureSession,
    poses: Sequence[tuple[int, ArrayLike]],
    auto: bool,
    prompt: Prompt | None,
    on_frame: Callable[[FrameNote], None] | None = None,
    on_report: Callable[[SettleReport], None] | None = None,
    hand_pose: HandPose | None = None,
) -> DriveOutcome:
    """Drive to ``poses`` ((index, q (n,) [rad])) and record a frame at each settled pose
    (its hand pose from ``hand_pose``, e.g. TF, when given, else the FK of the measured joints)."""

    def grab(report: SettleReport) -> None:
        if on_report is not None:
            on_report(report)
        frame = camera.grab()
        t_frame = time.time()
        st = fresh_state(driver.link, f"after grabbing the frame of pose {report.index}")
        T = None if hand_pose is None else hand_pose(t_frame, f"pose {report.index}")
        note = session.record(report.index, frame, st.positions_rad, T)
        if on_frame is not None:
            on_frame(note)

    return driver.run(poses, auto=auto, prompt=prompt, on_settled=grab)


def capture_manual(
    driver: PoseDriver,
    camera: Camera,
    session: CaptureSession,
    prompt: Prompt,
    on_frame: Callable[[FrameNote], None] | None = None,
    hand_pose: HandPose | None = None,
) -> int:
    """The user moves the arm (no command is sent); Enter records a frame once the arm is still, q ends."""
    n = 0
    while True:
        index = session.next_free_index()
        try:
            key = prompt(f"[frame {index:03d}] move the arm, then Enter = capture, q = finish").strip().lower()
        except EOFError:  # stdin ended (not a terminal, or a script's keys ran out): not a quit asked for
            raise ExocalError(INPUT_ENDED) from None
        if key == "q":
            return n
        if key:
            continue
        driver.wait_still(index)
        frame = camera.grab()
        t_frame = time.time()
        st = fresh_state(driver.link, f"after grabbing frame {index}")
        T = None if hand_pose is None else hand_pose(t_frame, f"frame {index}")
        note = session.record(index, frame, st.positions_rad, T)
        n += 1
        if on_frame is not None:
            on_frame(note)


def import_folder(
    camera: FolderCamera, session: CaptureSession, on_frame: Callable[[FrameNote], None] | None = None
) -> int:
    """Record every image of a ``folder:`` camera with its joints (images already recorded are skipped)."""
    done = session.captured
    n = 0
    for i in range(len(camera)):
        if i in done:
            continue
        camera.seek(i)
        frame = camera.grab()
        q = np.asarray(camera.last_joints_rad, dtype=np.float64)
        note = session.record(i, frame, q)
        n += 1
        if on_frame is not None:
            on_frame(note)
    return n
