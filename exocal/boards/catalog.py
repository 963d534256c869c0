"""What each preset board is for, and its size: the rows of ``print-board --list``."""

from __future__ import annotations

from dataclasses import dataclass

from exocal.boards.spec import extent_m, load_board, preset_names

#: The use of each shipped preset (docs/workflow.md says which board goes where).
PRESET_USES: dict[str, str] = {
    "even-larger-4x4": "hand board for hand-eye (`solve`, `capture`; the default), on the robot hand",
    "hand-4x2": "hand board with larger 40 mm markers: hand-eye with the camera farther away",
    "large-6x6": "36 small markers on one plate: close-range views (e.g. an eye-in-hand camera)",
    "coarse-3x3-arm1": "base board of arm1 for `pool-pnp` / `bimanual` (examples/station_*.json)",
    "coarse-3x3-arm2": "base board of arm2 for `bimanual`; shares ids with even-larger-4x4, never together",
    "charuco-5x7-36mm": "ChArUco board of industrial_calibration's public ABB data (print on A3)",
    "charuco-a4-6x8-25mm": "ChArUco hand board that prints on A4 (`solve --sim --board`, real captures)",
}


@dataclass(frozen=True)
class PresetRow:
    name: str
    use: str
    dictionary: str
    grid: str  # "4 x 4"
    marker_mm: float
    area_mm: tuple[float, float]  # marker area (width, height) [mm]
    ids: str  # "226..241"


def preset_rows() -> list[PresetRow]:
    rows = []
    for name in preset_names():
        spec = load_board(name)
        w, h = extent_m(spec)
        ids = f"{spec.ids[0]}..{spec.ids[-1]}" if spec.ids == list(range(spec.ids[0], spec.ids[-1] + 1)) else "mixed"
        rows.append(
            PresetRow(
                name,
                PRESET_USES.get(name, "(no description)"),
                spec.dictionary,
                f"{spec.squares_x} x {spec.squares_y} squares"
                if spec.kind == "charuco"
                else f"{spec.markers_x} x {spec.markers_y}",
                spec.marker_length_m * 1000.0,
                (w * 1000.0, h * 1000.0),
                ids,
            )
        )
    return rows
