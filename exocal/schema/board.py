"""The board spec (grid and ChArUco boards) of docs/formats.md."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import (
    Field,
    SerializerFunctionWrapHandler,
    StrictBool,
    model_serializer,
    model_validator,
)

from exocal.schema.common import Strict

_GRID_FIELDS = ("markers_x", "markers_y", "marker_separation_m")


_CHARUCO_FIELDS = ("squares_x", "squares_y", "square_length_m", "legacy_pattern")
#: A board length over this [m] is millimetres given for metres (the presets: 0.015-0.04 m markers).
MAX_LENGTH_M = 1.0


def _default_ids(data: dict[str, Any]) -> list[int]:
    """ChArUco boards: 0..N-1 (OpenCV's CharucoBoard order); grid boards must list theirs."""
    if (
        data.get("kind") == "charuco"
        and isinstance(data.get("squares_x"), int)
        and isinstance(data.get("squares_y"), int)
    ):
        return list(range(data["squares_x"] * data["squares_y"] // 2))
    return []


class BoardSpec(Strict):
    """A printed board: an ArUco GridBoard (``kind="grid"``, the default) or a ChArUco board.

    Grid boards need ``markers_x``, ``markers_y``, ``marker_separation_m`` and ``ids``;
    ChArUco boards need ``squares_x``, ``squares_y``, ``square_length_m`` and may give
    ``ids`` (default 0..N-1, N = squares_x * squares_y // 2) and ``legacy_pattern``.
    Fields of the other kind are refused; dumps leave them (and ``kind`` of grid boards) out.
    """

    format: Literal["exocal.board/1"] = "exocal.board/1"
    kind: Literal["grid", "charuco"] = "grid"
    name: str | None = None
    dictionary: str
    markers_x: int | None = Field(default=None, gt=0, description="grid: markers per printed row")
    markers_y: int | None = Field(default=None, gt=0, description="grid: marker rows")
    squares_x: int | None = Field(default=None, ge=2, description="charuco: chessboard squares per printed row")
    squares_y: int | None = Field(default=None, ge=2, description="charuco: chessboard square rows")
    square_length_m: float | None = Field(default=None, gt=0, description="charuco: chessboard square edge")
    marker_length_m: float = Field(gt=0)
    marker_separation_m: float | None = Field(default=None, gt=0, description="grid: gap between markers")
    legacy_pattern: StrictBool = Field(default=False, description="charuco: OpenCV's pre-4.6 layout of even-row boards")
    ids: list[int] = Field(
        default_factory=_default_ids,
        description="marker ids; grid: row-major, top-left first (required); charuco: default 0..N-1",
    )

    @model_validator(mode="after")
    def _fields_of_kind(self) -> BoardSpec:
        given = self.model_fields_set
        own: tuple[str, ...]
        other: tuple[str, ...]
        if self.kind == "grid":
            own, other = (*_GRID_FIELDS, "ids"), _CHARUCO_FIELDS
        else:
            own, other = ("squares_x", "squares_y", "square_length_m"), _GRID_FIELDS
        missing = [f for f in own if f not in given or getattr(self, f) is None]
        if missing:
            raise ValueError(f"a {self.kind} board needs {', '.join(missing)}")
        foreign = [f for f in other if f in given]
        if foreign:
            raise ValueError(f"{', '.join(foreign)} belong to the other board kind, not to a {self.kind} board")
        for f in ("marker_length_m", "square_length_m", "marker_separation_m"):
            v = getattr(self, f)
            if v is not None and v > MAX_LENGTH_M:
                raise ValueError(f"{f} {v:g}: expected metres, at most {MAX_LENGTH_M:g} m (millimetres given?)")
        if self.square_length_m is not None and self.marker_length_m >= self.square_length_m:
            raise ValueError(
                f"marker_length_m ({self.marker_length_m}) must be smaller than "
                f"square_length_m ({self.square_length_m})"
            )
        return self

    @model_serializer(mode="wrap")
    def _drop_other_kind(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        out: dict[str, Any] = handler(self)
        for f in (*_CHARUCO_FIELDS, "kind") if self.kind == "grid" else _GRID_FIELDS:
            out.pop(f, None)
        return out
