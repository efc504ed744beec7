"""MJCF of the objects: pegs on the table, the light spot, the light level, a specular probe.

* Two cylindrical and two cuboid pegs plus three other objects (ball, prism, block), free
  bodies with mass, in saturated colours (for U/V segmentation) on an objects area on the
  table beside the arm, outside the working space, watched by an overhead colour camera
  looking straight down. Every one can be taken from the side at the cell's a-priori grasp
  height (45 mm, :data:`vservo.cell.GRASP`; the wrist then clears the table by 5 mm): all
  stand 60 mm tall, and none is longer than the fingers (65 mm) along its longest edge.
* The light spot: a mocap body carrying a 4 mm emissive white sphere (renders saturated,
  255), placeable anywhere, hidden by parking it below the table (``LIGHT_SPOT_PARK_M``); the
  state "hidden" is thus part of ``mocap_pos`` (no model field changes).
* The light level: a mocap body without geoms whose x coordinate is the lamps' brightness
  relative to nominal (1.0). Like the spot's visibility it lives in ``mocap_pos``, so every
  process that mirrors the world's ``qpos`` and ``mocap_pos`` (the simulated cameras) renders
  with the world's light level, and a dimmer or a drift needs no model change.
* The specular probe: a chrome sphere (30 mm) on a mocap body, parked below the table;
  experiments put it next to the hand to test that a highlight does not fool a detector.

The mocap bodies come in this order (``mocap_pos`` rows): spot, light level, probe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_robot import names as N
from sim_robot.scene.config import SceneConfig
from sim_robot.scene.layout import fmt as _f

LIGHT_SPOT_RADIUS_M = 0.004
LIGHT_SPOT_PARK_M = (0.0, 0.0, -5.0)
"""Where the hidden light spot is parked (below the table plane)."""
LIGHT_SPOT_HIDDEN_BELOW_Z_M = -1.0
"""A light spot below this height counts as hidden. Visibility is encoded in the mocap
position alone, so mirroring ``qpos`` and ``mocap_pos`` into another process reproduces it."""
LIGHT_SPOT_GEOM_GROUP = 5
"""Geom group of the light spot: the stereo renderer leaves it out of the OpenGL pass and
composites the spot itself with exact pixel-area coverage (see :mod:`sim_robot.render`)."""
LIGHT_LEVEL_Z_M = -10.0
"""Height of the light-level mocap body (out of everything's way); its x is the level."""
HEXAGON_RADIUS_M = 0.027
"""The hexagonal prism's circumradius (46.8 mm across its flats)."""
PRISM_SIDE_M = 0.05
PRISM_HALF_HEIGHT_M = 0.03
SPECULAR_PROBE_RADIUS_M = 0.015
SPECULAR_PROBE_PARK_M = (0.0, 0.5, -6.0)
"""Where the specular probe waits, below the table and out of sight."""


def prism_vertices(side: float, half_h: float) -> str:
    """Equilateral triangular prism centred at the origin, axis z, one vertex towards +x."""
    return ngon_prism_vertices(side / math.sqrt(3.0), half_h, 3)


def ngon_prism_vertices(circumradius: float, half_h: float, n: int) -> str:
    """Regular ``n``-gon prism centred at the origin, axis z, one vertex towards +x."""
    pts = []
    for z in (-half_h, half_h):
        for k in range(n):
            a = 2.0 * math.pi * k / n
            pts.append((circumradius * math.cos(a), circumradius * math.sin(a), z))
    return " ".join(_f(*p) for p in pts)


def mocap_xml() -> str:
    """The light spot, the light level and the specular probe, in this mocap order."""
    return f"""
    <body name="{N.LIGHT_SPOT}" mocap="true" pos="{_f(*LIGHT_SPOT_PARK_M)}">
      <geom name="{N.LIGHT_SPOT_GEOM}" type="sphere" size="{_f(LIGHT_SPOT_RADIUS_M)}"
            material="spot" group="{LIGHT_SPOT_GEOM_GROUP}"/>
    </body>
    <body name="{N.LIGHT_LEVEL}" mocap="true" pos="1 0 {_f(LIGHT_LEVEL_Z_M)}"/>
    <body name="{N.SPECULAR_PROBE}" mocap="true" pos="{_f(*SPECULAR_PROBE_PARK_M)}">
      <geom name="{N.SPECULAR_PROBE_GEOM}" type="sphere" size="{_f(SPECULAR_PROBE_RADIUS_M)}"
            material="chrome"/>
    </body>"""


@dataclass(frozen=True)
class TableObject:
    """One object of the table: its geom, colour and outline seen from above."""

    name: str
    geom: str
    """MJCF attributes of its geom (type, size or mesh)."""
    half_height_m: float
    material: str
    outline: tuple[str, tuple[float, ...]]
    """("circle", (r,)), ("rect", (length, width)), ("triangle", (side,)) or ("hexagon",
    (circumradius,)), in the body frame (a vertex of the triangle and hexagon on +x)."""

    def outline_m(self, n: int = 48) -> np.ndarray:
        """(K, 2) its footprint's corners (a circle: ``n`` points) in the body frame."""
        kind, d = self.outline
        if kind == "rect":
            a, b = d[0] / 2, d[1] / 2
            return np.array([[a, b], [-a, b], [-a, -b], [a, -b]])
        if kind in ("triangle", "hexagon"):
            k = 3 if kind == "triangle" else 6
            r = d[0] / math.sqrt(3.0) if kind == "triangle" else d[0]
            t = np.arange(k) * 2.0 * math.pi / k
        else:
            r = d[0]
            t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
        return r * np.column_stack([np.cos(t), np.sin(t)])


TABLE_OBJECTS: tuple[TableObject, ...] = (
    TableObject(N.PEG_CYLINDER_SMALL, 'type="cylinder" size="0.015 0.03"', 0.03, "red",
                ("circle", (0.015,))),
    TableObject(N.PEG_CYLINDER_LARGE, 'type="cylinder" size="0.02 0.03"', 0.03, "blue",
                ("circle", (0.02,))),
    TableObject(N.PEG_CUBOID_SQUARE, 'type="box" size="0.015 0.015 0.03"', 0.03, "green",
                ("rect", (0.03, 0.03))),
    TableObject(N.PEG_CUBOID_FLAT, 'type="box" size="0.02 0.0125 0.03"', 0.03, "yellow",
                ("rect", (0.04, 0.025))),
    TableObject(N.OBJ_HEXAGON, 'type="mesh" mesh="hexagon"', PRISM_HALF_HEIGHT_M, "orange",
                ("hexagon", (HEXAGON_RADIUS_M,))),
    TableObject(N.OBJ_PRISM, 'type="mesh" mesh="prism"', PRISM_HALF_HEIGHT_M, "purple",
                ("triangle", (PRISM_SIDE_M,))),
    TableObject(N.OBJ_BLOCK, 'type="box" size="0.032 0.018 0.03"', 0.03, "cyan",
                ("rect", (0.064, 0.036))),
)  # fmt: skip
"""The table's objects, in :data:`sim_robot.names.TABLE_OBJECTS` order."""

DEFAULT_LAYOUT: dict[str, tuple[float, float, float]] = {
    N.PEG_CYLINDER_SMALL: (-0.115, 0.171, 0.0),
    N.PEG_CYLINDER_LARGE: (0.105, -0.174, 0.0),
    N.PEG_CUBOID_SQUARE: (-0.127, -0.085, -28.0),
    N.PEG_CUBOID_FLAT: (0.117, 0.079, 15.0),
    N.OBJ_HEXAGON: (-0.011, -0.127, -35.0),
    N.OBJ_PRISM: (0.109, -0.064, -28.0),
    N.OBJ_BLOCK: (0.003, 0.147, -128.0),
}
"""Each object's (dx, dy) from the objects area's centre (m) and yaw (deg) as the cell
starts: every one with a free grasp the arm reaches (``tests/unit/test_table_layout.py``)."""


def objects_xml(cfg: SceneConfig) -> str:
    ax, ay = cfg.objects_area_centre_m
    out = []
    for o in TABLE_OBJECTS:
        dx, dy, yaw = DEFAULT_LAYOUT[o.name]
        name, g, hz, mat = o.name, o.geom, o.half_height_m, o.material
        a = math.radians(yaw) / 2
        out.append(
            f'    <body name="{name}" pos="{_f(ax + dx, ay + dy, hz)}" '
            f'quat="{_f(math.cos(a), 0, 0, math.sin(a))}">\n'
            f'      <freejoint name="{name}_free"/>\n'
            f'      <geom name="{name}" {g} material="{mat}" density="700" class="collide"/>\n'
            f"    </body>"
        )
    return "\n".join(out)
