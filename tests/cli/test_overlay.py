"""The overlay picture draws with an open sim scene only when that scene is the one it would build."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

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
