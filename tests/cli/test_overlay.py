"""The overlay picture draws with an open sim scene only when that scene is the one it would build."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from exocal import boards
from exocal.cli.commands.overlay import reusable
from exocal.sim.scene import DEFAULT_BOARD

BOARD = boards.load_board(DEFAULT_BOARD)


def _scene(**kw: Any) -> Any:
    vis = SimpleNamespace(global_=SimpleNamespace(offwidth=1920, offheight=1080))
    base = {
        "name": "panda",
        "mode": "eye_to_hand",
        "board": BOARD,
        "board_scale": 1.0,
        "model": SimpleNamespace(vis=vis),
    }
    return SimpleNamespace(**{**base, **kw})


def _cap(size: tuple[int, int] = (1920, 1080), board: Any = BOARD) -> Any:
    return SimpleNamespace(manifest=SimpleNamespace(camera=SimpleNamespace(image_size=size)), board=board)


def test_only_the_scene_the_picture_would_build_is_reused():
    cal = SimpleNamespace(mode="eye_to_hand")
    assert reusable(_scene(), _cap(), cal)  # type: ignore[arg-type]
    other_board = boards.load_board("charuco-a4-6x8-25mm")
    for scene, cap, c in (
        (_scene(name="mjcf:arm.xml"), _cap(), cal),
        (_scene(mode="eye_in_hand"), _cap(), cal),
        (_scene(), _cap(board=other_board), cal),
        (_scene(board_scale=0.98), _cap(), cal),
        (_scene(), _cap(size=(2048, 1536)), cal),
        (_scene(), _cap(), SimpleNamespace(mode="eye_in_hand")),
    ):
        assert not reusable(scene, cap, c)  # type: ignore[arg-type]


def _frame_cap() -> Any:
    frame = SimpleNamespace(joint_positions=[0.0] * 7)
    manifest = SimpleNamespace(
        frames=[frame], robot=SimpleNamespace(model="panda"), camera=SimpleNamespace(image_size=(64, 48))
    )
    return SimpleNamespace(manifest=manifest, board=BOARD, T_hand_in_world=[np.eye(4)])


def _failing_scene(monkeypatch: pytest.MonkeyPatch, exc: BaseException) -> None:
    from exocal.cli.commands import overlay

    def new_scene(*_: Any) -> Any:
        raise exc

    monkeypatch.setattr(overlay, "_new_scene", new_scene)
    monkeypatch.setattr(overlay.calibration, "poses_in_mounts", lambda cal: (np.eye(4), np.eye(4)))


def test_a_machine_that_cannot_render_skips_the_picture_with_a_warning(monkeypatch, tmp_path, capsys):
    import mujoco

    from exocal.cli.commands.overlay import write_overlay

    _failing_scene(monkeypatch, mujoco.FatalError("an OpenGL platform library has not been loaded"))
    cal = SimpleNamespace(mode="eye_to_hand", K=np.eye(3))
    got = write_overlay(_frame_cap(), cal, 0, np.zeros((48, 64, 3), np.uint8), tmp_path / "o.png", None)  # type: ignore[arg-type]
    assert got is None and not (tmp_path / "o.png").exists()
    err = capsys.readouterr().err.replace("\n", " ")
    assert "o.png skipped: rendering failed (FatalError: an OpenGL platform library" in err


def test_a_programming_error_in_the_picture_is_not_hidden_as_a_render_failure(monkeypatch, tmp_path):
    from exocal.cli.commands.overlay import write_overlay

    _failing_scene(monkeypatch, KeyError("T_board_in_hand"))
    cal = SimpleNamespace(mode="eye_to_hand", K=np.eye(3))
    with pytest.raises(KeyError, match="T_board_in_hand"):
        write_overlay(_frame_cap(), cal, 0, np.zeros((48, 64, 3), np.uint8), tmp_path / "o.png", None)  # type: ignore[arg-type]
