"""capture --resume keeps the frames still on disk and refuses a pose list the capture was not taken with."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exocal.capture.resume import RESUME_TOL_RAD, resumable
from exocal.errors import InputFileError
from exocal.geometry import kinematics
from exocal.schema import CaptureManifest

MODEL = kinematics.panda()
POSES = np.array(
    [
        [0.1, -0.6, 0.0, -2.3, 0.0, 1.7, 0.7],
        [0.3, -0.5, 0.1, -2.2, 0.1, 1.8, 0.9],
        [-0.1, -0.7, 0.0, -2.4, -0.1, 1.6, 0.6],
    ]
)


def _capture(tmp_path: Path, on_disk: tuple[int, ...] = (0, 1)) -> CaptureManifest:
    (tmp_path / "frames").mkdir(parents=True)
    frames = []
    for i in (0, 1):
        q = POSES[i] + 0.001  # settled within the tolerance
        frames.append({"image": f"frames/{i:03d}.png", "T_hand_in_world": MODEL.T_hand_in_world(q).tolist(),
                       "joint_positions": q.tolist()})  # fmt: skip
        if i in on_disk:
            (tmp_path / "frames" / f"{i:03d}.png").write_bytes(b"png")
    return CaptureManifest.model_validate(
        {
            "format": "exocal.capture/1",
            "mode": "eye_to_hand",
            "board": "even-larger-4x4",
            "camera": {"image_size": [960, 540]},
            "frames": frames,
        }
    )


def test_the_frames_on_disk_taken_at_the_lists_poses_are_kept(tmp_path: Path) -> None:
    said: list[str] = []
    m = resumable(_capture(tmp_path), tmp_path, POSES, "poses.json", MODEL.joint_names, said.append)
    assert [f.image for f in m.frames] == ["frames/000.png", "frames/001.png"] and said == []
    manual = resumable(_capture(tmp_path / "manual"), tmp_path / "manual", None, "", MODEL.joint_names, said.append)
    assert len(manual.frames) == 2  # a manual capture has no list to compare with


def test_a_frame_whose_image_is_gone_is_captured_again(tmp_path: Path) -> None:
    said: list[str] = []
    m = resumable(_capture(tmp_path, on_disk=(1,)), tmp_path, POSES, "poses.json", MODEL.joint_names, said.append)
    assert [f.image for f in m.frames] == ["frames/001.png"]
    assert len(said) == 1 and said[0].startswith("frames/000.png is listed in") and "captured again" in said[0]


def test_another_pose_list_is_refused_naming_the_frame_and_joint(tmp_path: Path) -> None:
    other = POSES.copy()
    other[1, 2] += 10 * RESUME_TOL_RAD
    with pytest.raises(InputFileError) as exc:
        resumable(_capture(tmp_path), tmp_path, other, "holdout.json", MODEL.joint_names, print)
    msg = str(exc.value)
    assert "frames/001.png was taken 0.499 rad (panda_joint3) away from pose 1 of holdout.json" in msg
    assert "resume with the pose list it was captured with" in msg
    loose = resumable(_capture(tmp_path / "c"), tmp_path / "c", other, "holdout.json", MODEL.joint_names, print, 0.3)
    assert len(loose.frames) == 2  # a capture settled to 0.3 rad: its frames may be that far off
    with pytest.raises(InputFileError, match=r"frames/001.png is pose 1, but short.json has 1"):
        resumable(_capture(tmp_path / "b"), tmp_path / "b", POSES[:1], "short.json", MODEL.joint_names, print)
