"""What the print page shows around the marker area (never on it): the mounting outline, the board
frame's origin and axes, and a key with each marker's id.

The board frame (docs/frames.md): origin at the centre of the marker area, x to the right, y up
(towards the top of the page), z out of the print. The outline sits ``MOUNT_MM`` outside the
marker area: glue the print flat inside it and keep the white border free.
"""

from __future__ import annotations

from PIL import ImageDraw, ImageFont

from exocal.boards.spec import extent_m, geometry
from exocal.schema import BoardSpec

MOUNT_MM = 4.0  # mounting outline distance outside the marker area [mm]
KEY_MM = 34.0  # height of the id key [mm]


def _px(mm: float, dpi: float) -> int:
    return round(mm * dpi / 25.4)


def _dashed_rect(draw: ImageDraw.ImageDraw, box: tuple[int, int, int, int], dash: int, width: int) -> None:
    x0, y0, x1, y1 = box
    for x in range(x0, x1, 2 * dash):
        draw.rectangle((x, y0, min(x + dash, x1), y0 + width - 1), fill=0)
        draw.rectangle((x, y1 - width + 1, min(x + dash, x1), y1), fill=0)
    for y in range(y0, y1, 2 * dash):
        draw.rectangle((x0, y, x0 + width - 1, min(y + dash, y1)), fill=0)
        draw.rectangle((x1 - width + 1, y, x1, min(y + dash, y1)), fill=0)


def _arrow(draw: ImageDraw.ImageDraw, a: tuple[int, int], b: tuple[int, int], width: int, head: int) -> None:
    draw.line((a, b), fill=0, width=width)
    ay, (bx, by) = a[1], b
    if ay == by:  # horizontal, pointing right
        draw.polygon([(bx, by), (bx - head, by - head // 2), (bx - head, by + head // 2)], fill=0)
    else:  # vertical, pointing up
        draw.polygon([(bx, by), (bx - head // 2, by + head), (bx + head // 2, by + head)], fill=0)


def key_space_px(dpi: int) -> int:
    """Page height [px] the id key needs below the marker area (outline, labels and key)."""
    return _px(KEY_MM + 14.0, dpi)


def outline_box(
    board_origin_px: tuple[int, int], board_size_px: tuple[int, int], dpi: int
) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) [px] of the mounting outline on the page."""
    m = _px(MOUNT_MM, dpi)
    (bx, by), (bw, bh) = board_origin_px, board_size_px
    return bx - m, by - m, bx + bw + m, by + bh + m


def draw_marks(
    draw: ImageDraw.ImageDraw,
    spec: BoardSpec,
    board_origin_px: tuple[int, int],
    board_size_px: tuple[int, int],
    dpi: int,
    font: ImageFont.FreeTypeFont | ImageFont.ImageFont,
    free_below_px: int,
) -> bool:
    """Draw the outline, origin ticks, axes and (when ``free_below_px`` allows) the id key; True if the key fit."""
    x0, y0, x1, y1 = outline_box(board_origin_px, board_size_px, dpi)
    lw = max(1, _px(0.25, dpi))
    _dashed_rect(draw, (x0, y0, x1, y1), _px(2.0, dpi), lw)
    (bx, by), (bw, bh) = board_origin_px, board_size_px
    cx, cy = bx + bw // 2, by + bh // 2
    tick = _px(MOUNT_MM - 2.0, dpi)  # the centre lines' ticks stop 2 mm before the marker area
    for a, b in (((cx, y0), (cx, y0 + tick)), ((cx, y1 - tick), (cx, y1)), ((x0, cy), (x0 + tick, cy)),
                 ((x1 - tick, cy), (x1, cy))):  # fmt: skip
        draw.line((a, b), fill=0, width=2 * lw)
    # axes outside the outline: x along the bottom edge from the centre tick, y along the left edge
    off, ln, head = _px(2.0, dpi), _px(15.0, dpi), _px(2.0, dpi)
    _arrow(draw, (cx, y1 + off), (cx + ln, y1 + off), 2 * lw, head)
    draw.text((cx + ln + off, y1 + off), "x", fill=0, font=font, anchor="lm")
    _arrow(draw, (x0 - off, cy), (x0 - off, cy - ln), 2 * lw, head)
    draw.text((x0 - off, cy - ln - off), "y", fill=0, font=font, anchor="mb")
    draw.text((x0, y1 + _px(5.0, dpi)), "mount: glue inside the dashed line, keep its white border", fill=0, font=font)
    if free_below_px < key_space_px(dpi):
        return False
    _draw_key(draw, spec, (x0, y1 + _px(11.0, dpi)), _px(KEY_MM, dpi), dpi, font, lw)
    return True


def _key_layout(spec: BoardSpec) -> tuple[int, int, dict[tuple[int, int], int]]:
    """(columns, rows, (column, row) -> marker id) of the key: the marker grid, or a ChArUco board's
    squares (the empty ones are its black squares)."""
    if spec.kind == "charuco":
        sx, sy, length = int(spec.squares_x or 1), int(spec.squares_y or 1), float(spec.square_length_m or 1.0)
        w, h = extent_m(spec)
        at = {}
        for marker_id, c in geometry(spec).corners_by_id.items():
            x, y = c[:, 0].mean(), c[:, 1].mean()
            at[(int((x + w / 2) // length), int((h / 2 - y) // length))] = marker_id
        return sx, sy, at
    nx, ny = int(spec.markers_x or 1), int(spec.markers_y or 1)
    return nx, ny, {(k % nx, k // nx): i for k, i in enumerate(spec.ids)}


def _draw_key(
    draw: ImageDraw.ImageDraw,
    spec: BoardSpec,
    top_left: tuple[int, int],
    height_px: int,
    dpi: int,
    font: ImageFont.FreeTypeFont | ImageFont.ImageFont,
    lw: int,
) -> None:
    """A small map of the board: each marker's id in its place, the origin and the axes."""
    nx, ny, at = _key_layout(spec)
    cell = max(_px(4.0, dpi), (height_px - _px(8.0, dpi)) // ny)
    kx, ky = top_left
    ky += _px(6.0, dpi)
    draw.text((kx, top_left[1]), "key (not to scale): marker ids, board frame origin and axes", fill=0, font=font)
    for r in range(ny):
        for c in range(nx):
            box = (
                kx + c * cell,
                ky + r * cell,
                kx + (c + 1) * cell - _px(0.6, dpi),
                ky + (r + 1) * cell - _px(0.6, dpi),
            )
            draw.rectangle(box, outline=0, width=lw)
            mid = ((box[0] + box[2]) // 2, (box[1] + box[3]) // 2)
            if (c, r) in at:
                draw.text(mid, str(at[(c, r)]), fill=0, font=font, anchor="mm")
    ox, oy = kx + nx * cell // 2, ky + ny * cell // 2
    rad = _px(1.0, dpi)
    draw.ellipse((ox - rad, oy - rad, ox + rad, oy + rad), fill=0)
    tx = kx + nx * cell + _px(6.0, dpi)
    _arrow(draw, (tx, oy), (tx + _px(10.0, dpi), oy), 2 * lw, _px(1.5, dpi))
    draw.text((tx + _px(11.0, dpi), oy), "x", fill=0, font=font, anchor="lm")
    _arrow(draw, (tx, oy), (tx, oy - _px(10.0, dpi)), 2 * lw, _px(1.5, dpi))
    draw.text((tx, oy - _px(11.0, dpi)), "y", fill=0, font=font, anchor="mb")
    draw.text((tx + _px(3.0, dpi), oy + _px(3.0, dpi)), "origin: centre of the marker area (dot);", fill=0, font=font)
    draw.text((tx + _px(3.0, dpi), oy + _px(7.5, dpi)), "z out of the page", fill=0, font=font)
