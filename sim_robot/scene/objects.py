"""MJCF of the objects: pegs on the table, the light spot, the light level, a specular probe.

* Two cylindrical and two cuboid pegs plus three other objects (ball, prism, block), free
  bodies with mass, in saturated colours (for U/V segmentation) on an objects area on the
  table beside the arm, reachable with the fingers down, outside the working space, and
  watched by an overhead colour camera looking straight down.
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
SPECULAR_PROBE_RADIUS_M = 0.015
SPECULAR_PROBE_PARK_M = (0.0, 0.5, -6.0)
"""Where the specular probe waits, below the table and out of sight."""


def prism_vertices(side: float, half_h: float) -> str:
    """Equilateral triangular prism centred at the origin, axis z, one vertex towards +x."""
    r = side / math.sqrt(3.0)
    pts = []
    for z in (-half_h, half_h):
        for k in range(3):
            a = 2.0 * math.pi * k / 3.0
            pts.append((r * math.cos(a), r * math.sin(a), z))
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


def objects_xml(cfg: SceneConfig) -> str:
    ax, ay = cfg.objects_area_centre_m
    objs = [  # name, dx, dy, yaw_deg, geom attrs, half height, material
        (N.PEG_CYLINDER_SMALL, -0.09, -0.12, 0, 'type="cylinder" size="0.015 0.03"', 0.03,
         "red"),
        (N.PEG_CYLINDER_LARGE, -0.09, 0.02, 0, 'type="cylinder" size="0.02 0.025"', 0.025,
         "blue"),
        (N.PEG_CUBOID_SQUARE, 0.01, -0.12, 20, 'type="box" size="0.015 0.015 0.03"', 0.03,
         "green"),
        (N.PEG_CUBOID_FLAT, 0.01, 0.02, -35, 'type="box" size="0.02 0.0125 0.03"', 0.03,
         "yellow"),
        (N.OBJ_BALL, 0.09, -0.12, 0, 'type="sphere" size="0.02"', 0.02, "orange"),
        (N.OBJ_PRISM, 0.09, 0.02, 10, 'type="mesh" mesh="prism"', 0.02, "purple"),
        (N.OBJ_BLOCK, 0.0, 0.14, 60, 'type="box" size="0.05 0.02 0.015"', 0.015, "cyan"),
    ]  # fmt: skip
    out = []
    for name, dx, dy, yaw, g, hz, mat in objs:
        a = math.radians(yaw) / 2
        out.append(
            f'    <body name="{name}" pos="{_f(ax + dx, ay + dy, hz)}" '
            f'quat="{_f(math.cos(a), 0, 0, math.sin(a))}">\n'
            f'      <freejoint name="{name}_free"/>\n'
            f'      <geom name="{name}" {g} material="{mat}" density="700" class="collide"/>\n'
            f"    </body>"
        )
    return "\n".join(out)
