"""MJCF of the board with holes: one free body (plate on a stand).

The plate's top surface is at z = 0.22 m, just below the working space, so both stereo
cameras see it below the working-space image region. The holes are VISUAL ONLY: dark, 1 mm
thin inset geoms (no collision) on the solid plate, and a site of the same name at each
hole centre on the plate surface. Insertion is not simulated.
"""

from __future__ import annotations

from sim_robot import names as N
from sim_robot.scene.config import SceneConfig
from sim_robot.scene.layout import fmt as _f

BOARD_TOP_Z_M = 0.22


def board_xml(cfg: SceneConfig) -> str:
    cx, cy, _ = cfg.ws_centre_base_m
    top = BOARD_TOP_Z_M
    plate = (0.09, 0.15, 0.01)  # half sizes: 180 x 300 x 20 mm
    holes = [  # (name, y offset, geom xml without name/pos)
        (N.HOLE_CIRCLE_LARGE, -0.12, 'type="cylinder" size="0.0225 0.0005"'),
        (N.HOLE_CIRCLE_SMALL, -0.06, 'type="cylinder" size="0.0185 0.0005"'),
        (N.HOLE_SQUARE, 0.0, 'type="box" size="0.019 0.019 0.0005"'),
        (N.HOLE_RECTANGLE, 0.06, 'type="box" size="0.0165 0.024 0.0005"'),
        (N.HOLE_TRIANGLE, 0.12, 'type="mesh" mesh="hole_triangle"'),
    ]
    hole_xml = "\n".join(
        f'        <geom name="{n}" {g} pos="0 {_f(y)} 0" material="hole"/>\n'
        f'        <site name="{n}" pos="0 {_f(y)} 0" size="0.002" rgba="0 0 0 0"/>'
        for n, y, g in holes
    )
    return f"""
    <body name="{N.BOARD}" pos="{_f(cx, cy, top)}">
      <freejoint name="{N.BOARD}_free"/>
      <geom name="{N.BOARD_PLATE_GEOM}" type="box" size="{_f(*plate)}" pos="0 0 {_f(-plate[2])}"
            material="board" mass="1.5" class="collide"/>
      <geom type="box" size="0.02 0.02 {_f((top - 0.04) / 2)}" pos="0 0 {_f(-(top + 0.0) / 2)}"
            material="stand" mass="0.5" class="collide"/>
      <geom type="box" size="0.10 0.12 0.01" pos="0 0 {_f(-top + 0.01)}" material="stand"
            mass="6" class="collide"/>
{hole_xml}
    </body>"""
