"""The printed board as a thin textured box, mounted on a body of an ``MjSpec``.

The board body's frame IS the exocal board frame (origin at the centre of the
marker area, x right along the rows, y up the print, z out of the print): the
box is shifted by half its thickness along -z so its +z face is the printed
surface at z = 0. A 2D texture on a box maps the image's top-left to the
(-x, +y) corner of the +z face, which is the board's (-x, +y) corner as
boards.board_image draws it. The face is larger than the marker area by a
white quiet zone.
"""

from __future__ import annotations

from typing import Any

import cv2
import mujoco
import numpy as np

from exocal import boards
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec
from exocal.sim.panda_model import GREY, set_pose

#: Texture width target [px]: corners stay sharp at 1080p even when the board fills much of the view.
MIN_TEXTURE_PX = 4000
#: Minimum white quiet zone around the marker area, in marker lengths (2 marker bits for 6x6).
QUIET_ZONE_MARKERS = 0.25
#: Texture sides are multiples of this, so OpenGL's mipmap halvings stay exact (an odd level size
#: shifts the filtered content by up to half a texel of that level: a visible geometric error).
TEXTURE_ALIGN_PX = 256
BOARD_THICKNESS_M = 0.002
PLATE_THICKNESS_M = 0.006


def marker_px_for(spec: BoardSpec, min_width_px: int = MIN_TEXTURE_PX) -> int:
    """Marker edge [px] in the texture: a multiple of the marker's bit count (and of 10 so a marker/10
    separation is whole pixels) giving at least ``min_width_px`` across the marker (ChArUco: chessboard) area."""
    bits = boards.get_dictionary(spec.dictionary).markerSize + 2
    step = int(np.lcm(bits, 10))
    width_in_markers = boards.extent_m(spec)[0] / spec.marker_length_m
    k = int(np.ceil(min_width_px / (width_in_markers * step)))
    return k * step


def texture_image(spec: BoardSpec) -> tuple[np.ndarray, float, tuple[int, int]]:
    """(H, W) uint8 board image centred in its white quiet zone, its px per (spec) metre, and the
    (x, y) margins [px]. W and H are multiples of TEXTURE_ALIGN_PX."""
    marker_px = marker_px_for(spec)
    px_per_m = marker_px / spec.marker_length_m
    img = boards.board_image(spec, px_per_m)
    min_margin = QUIET_ZONE_MARKERS * marker_px
    margins = []
    for side in (img.shape[1], img.shape[0]):
        total = int(np.ceil((side + 2 * min_margin) / TEXTURE_ALIGN_PX)) * TEXTURE_ALIGN_PX
        if (total - side) % 2:
            total += TEXTURE_ALIGN_PX  # never: marker_px_for keeps sides even
        margins.append((total - side) // 2)
    mx, my = margins
    padded = cv2.copyMakeBorder(img, my, my, mx, mx, cv2.BORDER_CONSTANT, value=255)
    return padded, px_per_m, (mx, my)


def add_board(
    spec: mujoco.MjSpec,
    parent: Any,
    board: BoardSpec,
    T_board_in_parent: Array,
    scale: float = 1.0,
    name: str = "board",
    plate: bool = True,
    ink_reflectance: float = 0.0,
) -> Any:
    """Add the board body ``name`` (frame = exocal board frame) under ``parent``; returns the body.

    ``scale`` prints the board at ``scale`` x its spec size. ``plate`` adds a grey backing plate.
    ``ink_reflectance`` is the black ink's albedo relative to the paper (printed black is not 0).
    """
    img, px_per_m, _ = texture_image(board)
    if ink_reflectance > 0.0:
        img = np.rint(ink_reflectance * 255.0 + img * (1.0 - ink_reflectance)).astype(np.uint8)
    h_px, w_px = img.shape
    rgb = np.ascontiguousarray(np.repeat(img[:, :, None], 3, axis=2))
    tex = spec.add_texture()
    tex.name = f"{name}_tex"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.width = w_px
    tex.height = h_px
    tex.nchannel = 3
    tex.data = rgb.tobytes()
    mat = spec.add_material()
    mat.name = f"{name}_mat"
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    mat.texuniform = False
    mat.texrepeat = [1.0, 1.0]
    mat.specular = 0.0
    mat.shininess = 0.0
    mat.reflectance = 0.0
    mat.rgba = [1.0, 1.0, 1.0, 1.0]

    half_w = w_px / px_per_m * scale / 2.0
    half_h = h_px / px_per_m * scale / 2.0
    body = parent.add_body()
    body.name = name
    set_pose(body, T_board_in_parent)
    g = body.add_geom()
    g.name = f"{name}_print"
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = [half_w, half_h, BOARD_THICKNESS_M / 2.0]
    g.pos = [0.0, 0.0, -BOARD_THICKNESS_M / 2.0]
    g.material = mat.name
    g.contype = 0
    g.conaffinity = 0
    g.mass = 0.05
    if plate:
        p = body.add_geom()
        p.name = f"{name}_plate"
        p.type = mujoco.mjtGeom.mjGEOM_BOX
        p.size = [half_w + 0.006, half_h + 0.006, PLATE_THICKNESS_M / 2.0]
        p.pos = [0.0, 0.0, -BOARD_THICKNESS_M - PLATE_THICKNESS_M / 2.0]
        p.rgba = GREY
        p.contype = 0
        p.conaffinity = 0
        p.mass = 0.1
    return body
