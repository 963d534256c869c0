"""Boards: the printed targets (spec and presets, rendering of the print, the 100 % print page).

The package itself is the board-spec API (:mod:`exocal.boards.spec`): ``boards.load_board``,
``boards.geometry``, ... ; :mod:`~exocal.boards.render` draws a board's print into an image
and :mod:`~exocal.boards.print_page` lays it out on paper.
"""

from exocal.boards.spec import (
    BOARDS_DIR,
    BoardGeometry,
    board_from_dict,
    board_image,
    check_board,
    check_disjoint,
    cv_board,
    cv_charuco_board,
    cv_grid_board,
    dictionary_names,
    extent_m,
    gap_m,
    geometry,
    get_dictionary,
    load_board,
    n_markers,
    points_per_id,
    preset_names,
    spec_json,
)

__all__ = [
    "BOARDS_DIR",
    "BoardGeometry",
    "board_from_dict",
    "board_image",
    "check_board",
    "check_disjoint",
    "cv_board",
    "cv_charuco_board",
    "cv_grid_board",
    "dictionary_names",
    "extent_m",
    "gap_m",
    "geometry",
    "get_dictionary",
    "load_board",
    "n_markers",
    "points_per_id",
    "preset_names",
    "spec_json",
]
