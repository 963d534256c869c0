"""Station config (docs/formats.md) -> per-arm boards and ``T_board_in_base``; bimanual composition.

A station lists the arms of one rig, each with a base board on a 3D-printed mount at a
known pose ``board_in_base`` in that arm's base frame. ``mirror_x: true`` is a mount
printed mirror-image along x: the x of ``board_in_base.xyz_m`` is negated (nothing else).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from exocal import boards
from exocal.errors import BoardError, ExocalError, InputFileError
from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.schema import ArmConfig, BoardSpec, StationConfig
from exocal.schema.json_io import load_json, validation_message

#: A base board farther from its arm's base than this [m] is a unit slip (millimetres for metres), not a mount.
MAX_BOARD_DISTANCE_M = 5.0
#: An angle of board_in_base beyond a full turn is degrees given for radians.
MAX_ANGLE_RAD = 2.0 * np.pi + 1e-9
#: An arm name: it becomes the ROS frame ``<name>_arm_base`` of the exports.
ARM_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*$")


class StationError(ExocalError):
    """A station config that is valid JSON but cannot be used (unknown arm, sides, ids)."""


@dataclass(frozen=True)
class StationArm:
    name: str
    side: str  # "left" | "right"
    board: BoardSpec
    T_board_in_base: Array  # (4, 4) [m], mirror_x already applied
    mirror_x: bool


@dataclass(frozen=True)
class Station:
    world: str
    arms: dict[str, StationArm]  # by arm name, in file order
    source: str = "<station>"

    def arm(self, name: str) -> StationArm:
        if name not in self.arms:
            raise StationError(f"{self.source}: unknown arm '{name}'; this station has arms: {', '.join(self.arms)}")
        return self.arms[name]

    @property
    def boards(self) -> dict[str, BoardSpec]:
        """Board of each arm, keyed by arm name."""
        return {name: a.board for name, a in self.arms.items()}

    def left_right(self) -> tuple[StationArm, StationArm]:
        """(left arm, right arm) of a bimanual station: exactly one arm per side."""
        by_side: dict[str, list[str]] = {"left": [], "right": []}
        for a in self.arms.values():
            by_side[a.side].append(a.name)
        if len(self.arms) != 2 or len(by_side["left"]) != 1 or len(by_side["right"]) != 1:
            found = ", ".join(f"{a.name}={a.side}" for a in self.arms.values())
            raise StationError(
                f"{self.source}: bimanual needs exactly two arms, one with side 'left' and one with side 'right'; "
                f"found {found}"
            )
        left = self.arms[by_side["left"][0]]
        if self.world != left.name:
            raise StationError(
                f"{self.source}: field 'world' is '{self.world}' but the bimanual world is the left arm's base "
                f"('{left.name}', side 'left'): set world to '{left.name}' or swap the arms' sides"
            )
        return left, self.arms[by_side["right"][0]]


def T_board_in_base(arm: ArmConfig) -> Array:
    """(4, 4) board pose in the arm base [m]; rpy is extrinsic x-y-z [rad]; mirror_x negates x."""
    xyz = np.asarray(arm.board_in_base.xyz_m, dtype=np.float64).copy()
    if arm.mirror_x:
        xyz[0] = -xyz[0]
    return se3.make_T(se3.rpy_to_R(arm.board_in_base.rpy_rad), xyz)


def station_from_config(cfg: StationConfig, source: str = "<station>", folder: Path | None = None) -> Station:
    """Resolve boards, check names, world and id overlap (refused with both board names and ids).

    ``folder``: the station file's folder, where a relative board path is looked for first (then in the
    working folder, where earlier versions looked)."""
    arms: dict[str, StationArm] = {}
    for i, a in enumerate(cfg.arms):
        if not ARM_NAME.match(a.name):
            raise StationError(
                f"{source}: arms[{i}].name '{a.name}': expected letters, digits, '_' and '-', starting with a letter "
                f"or '_' (it names the ROS frame '{a.name}_arm_base' of exports)"
            )
        if a.name in arms:
            raise StationError(f"{source}: arms[{i}].name '{a.name}' is used twice; arm names must be unique")
        try:
            spec = boards.load_board(_board_path(a.board, folder))
        except (BoardError, InputFileError) as exc:
            raise StationError(f"{source}: arms[{i}] ('{a.name}') board: {exc}") from exc
        if spec.name is None:
            spec = spec.model_copy(update={"name": f"{a.name}-board"})
        turn = max(abs(v) for v in a.board_in_base.rpy_rad)
        if turn > MAX_ANGLE_RAD:
            raise StationError(
                f"{source}: arms[{i}] ('{a.name}') board_in_base.rpy_rad {list(a.board_in_base.rpy_rad)}: expected "
                f"radians, each within +/- {MAX_ANGLE_RAD:.4f} (2 pi; degrees given?)"
            )
        far = float(np.linalg.norm(a.board_in_base.xyz_m))
        if far > MAX_BOARD_DISTANCE_M:
            raise StationError(
                f"{source}: arms[{i}] ('{a.name}') board_in_base.xyz_m {list(a.board_in_base.xyz_m)} puts the board "
                f"{far:.1f} m from the base: expected metres, at most {MAX_BOARD_DISTANCE_M:g} m (millimetres given?)"
            )
        arms[a.name] = StationArm(a.name, a.side, spec, T_board_in_base(a), a.mirror_x)
    if cfg.world not in arms:
        raise StationError(
            f"{source}: field 'world' is '{cfg.world}', expected one of the arm names: {', '.join(arms)}"
        )
    try:
        boards.check_disjoint({f"{n} ({s.name})": s for n, s in ((n, a.board) for n, a in arms.items())})
    except BoardError as exc:
        raise StationError(f"{source}: {exc}") from exc
    return Station(cfg.world, arms, source)


def _board_path(board: str | BoardSpec, folder: Path | None) -> str | Path | BoardSpec:
    """A relative board file path as seen from the station's ``folder`` when it is there; else as given."""
    if isinstance(board, BoardSpec) or folder is None or Path(board).is_absolute():
        return board
    near = folder / board
    return near if board.endswith(".json") and near.is_file() else board


def load_station(path: Path | str) -> Station:
    data = load_json(path)
    try:
        cfg = StationConfig.model_validate(data)
    except ValidationError as exc:
        raise InputFileError(path, f"not a valid StationConfig: {validation_message(exc)}") from exc
    return station_from_config(cfg, str(path), Path(path).parent)


def T_cam_in_base(T_board_in_base: Array, T_board_in_cam: Array) -> Array:
    """``T_cam_in_base = T_board_in_base @ inv(T_board_in_cam)`` (4, 4) [m]."""
    return se3.compose(T_board_in_base, se3.invert(T_board_in_cam))


def T_right_base_in_left_base(T_cam_in_left_base: Array, T_cam_in_right_base: Array) -> Array:
    """``T_cam_in_left_base @ inv(T_cam_in_right_base)`` (4, 4) [m]: the right base placed in the world."""
    return se3.compose(T_cam_in_left_base, se3.invert(T_cam_in_right_base))
