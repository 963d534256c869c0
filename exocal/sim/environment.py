"""Background of the simulated lab: floor, table under the robot base, skybox and lights.

The lights are set so the white of a board facing the camera stays well
below saturation (checked in tests/test_sim_scene.py: board white in ~150-250).
"""

from __future__ import annotations

import mujoco

TABLE_TOP_Z_M = 0.0
FLOOR_Z_M = -0.76
BOARD_GROUP = 3  # geom group of the board print and plate (hidden by render_view(board=False))


def add_environment(spec: mujoco.MjSpec) -> None:
    """Add floor, table, skybox and lights to ``spec`` (robot base at the world origin on the table)."""
    sky = spec.add_texture()
    sky.name = "exocal_sky"
    sky.type = mujoco.mjtTexture.mjTEXTURE_SKYBOX
    sky.builtin = mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
    sky.rgb1 = [0.62, 0.66, 0.70]
    sky.rgb2 = [0.30, 0.32, 0.35]
    sky.width = 512
    sky.height = 3072

    grid = spec.add_texture()
    grid.name = "exocal_floor_tex"
    grid.type = mujoco.mjtTexture.mjTEXTURE_2D
    grid.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    grid.rgb1 = [0.36, 0.37, 0.38]
    grid.rgb2 = [0.30, 0.31, 0.32]
    grid.width = 512
    grid.height = 512
    floor_mat = spec.add_material()
    floor_mat.name = "exocal_floor"
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = grid.name
    floor_mat.texrepeat = [8.0, 8.0]
    floor_mat.texuniform = True
    floor_mat.reflectance = 0.0

    wb = spec.worldbody
    floor = wb.add_geom()
    floor.name = "exocal_floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    # size[2]: the plane's render grid [m]. Lights have no specular part and the lighting is directional,
    # so the grid changes no shading: 1 m draws 144 quads instead of 14400 (~12 ms less per 1080p frame;
    # one pixel of the 20 `solve --sim` frames differs, at the horizon; no corner moves)
    floor.size = [6.0, 6.0, 1.0]
    floor.pos = [0.0, 0.0, FLOOR_Z_M]
    floor.material = floor_mat.name

    top = wb.add_geom()
    top.name = "exocal_table_top"
    top.type = mujoco.mjtGeom.mjGEOM_BOX
    top.size = [0.55, 0.45, 0.02]
    top.pos = [0.3, 0.0, TABLE_TOP_Z_M - 0.02]
    top.rgba = [0.55, 0.42, 0.30, 1.0]
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            leg = wb.add_geom()
            leg.type = mujoco.mjtGeom.mjGEOM_BOX
            leg.size = [0.025, 0.025, (TABLE_TOP_Z_M - 0.04 - FLOOR_Z_M) / 2.0]
            leg.pos = [0.3 + sx * 0.5, sy * 0.4, (TABLE_TOP_Z_M - 0.04 + FLOOR_Z_M) / 2.0]
            leg.rgba = [0.25, 0.25, 0.27, 1.0]

    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    for name, pos, direction, diffuse, shadow in (
        ("exocal_key", [0.9, 0.8, 2.4], [-0.3, -0.3, -1.0], 0.35, True),
        ("exocal_fill", [1.8, -1.2, 1.6], [-1.0, 0.6, -0.5], 0.2, False),
    ):
        light = wb.add_light()
        light.name = name
        light.pos = pos
        light.dir = direction
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        light.diffuse = [diffuse] * 3
        light.specular = [0.0, 0.0, 0.0]
        light.ambient = [0.0, 0.0, 0.0]
        light.castshadow = shadow
