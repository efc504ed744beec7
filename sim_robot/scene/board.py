"""MJCF of the board with holes: one free body (plate on a stand).

The plate's top surface is at z = 0.22 m, just below the working space, so both stereo
cameras see it below the working-space image region. The holes are VISUAL ONLY: dark, 1 mm
thin inset geoms (no collision) on the solid plate, and a site of the same name at each
hole's centre of area on the plate surface. Insertion is not simulated.

Layout (board frame: x along the plate's 180 mm edges, towards the stereo head; y along the
300 mm edges): two rows, x = -42 mm (far) the two circles, the square and the rectangle,
x = +42 mm (near) the triangle (at +38 mm: its side is 60 mm) and the two distractor holes
no peg fits, a cross and an L (two boxes each). Every opening is at least 15 mm from the
next and from the plate's edge (the tightest: the triangle's vertex, 17 mm from the near
edge; ``tests/unit/test_sim_scene.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

from sim_robot import names as N
from sim_robot.scene.config import SceneConfig
from sim_robot.scene.layout import fmt as _f

BOARD_TOP_Z_M = 0.22
PLATE_HALF_SIZE_M = (0.09, 0.15, 0.01)
"""Half sizes of the plate: 180 x 300 x 20 mm."""
TRIANGLE_HOLE_SIDE_M = 0.060
"""Side of the triangular opening (the prism's is 50 mm: it fits; mesh ``hole_triangle``,
one vertex towards +x, centred on its centroid: ``sim_robot/scene/model.py``)."""


@dataclass(frozen=True)
class HolePart:
    """One geom of an opening in the hole's own frame (its site at the origin, axes the
    board's): ``kind`` "cylinder" (``size`` = (radius,)), "box" (half sizes (x, y)) or
    "triangle" (``size`` = (side,))."""

    kind: str
    size: tuple[float, ...]
    offset_m: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class HoleSpec:
    name: str
    centre_m: tuple[float, float]
    """(x, y) of the opening's centre of area on the plate (board frame)."""
    parts: tuple[HolePart, ...]


_INSET_Z_M = -0.0004
"""Centre height of the 1 mm hole geoms: their top 0.1 mm above the plate's (clear of depth
fighting), not 0.5 mm: a camera ~24 deg above the plate would see a protruding slab's front
wall as part of the opening (+1.1 mm towards the camera)."""
_ARM = 0.007  # half width of the cross's and the L's bars: 14 mm bars
HOLES: tuple[HoleSpec, ...] = (
    HoleSpec(N.HOLE_CIRCLE_LARGE, (-0.042, -0.101), (HolePart("cylinder", (0.0225,)),)),
    HoleSpec(N.HOLE_CIRCLE_SMALL, (-0.042, -0.034), (HolePart("cylinder", (0.0185,)),)),
    HoleSpec(N.HOLE_SQUARE, (-0.042, 0.030), (HolePart("box", (0.019, 0.019)),)),
    HoleSpec(N.HOLE_RECTANGLE, (-0.042, 0.099), (HolePart("box", (0.0165, 0.024)),)),
    HoleSpec(N.HOLE_TRIANGLE, (0.038, -0.0835), (HolePart("triangle", (TRIANGLE_HOLE_SIDE_M,)),)),
    # a plus sign of 42 mm span (the proportions of vservo's synthetic "cross")
    HoleSpec(N.HOLE_CROSS, (0.042, 0.004),
             (HolePart("box", (0.021, _ARM)), HolePart("box", (_ARM, 0.021)))),
    # an L of 42 x 28 mm with 14 mm bars (the synthetic "ell"), about its centre of area:
    # the long bar along x (towards the camera: foreshortened in the stereo views, so no
    # finger-like dark bar there), the foot towards +y at the -x end
    HoleSpec(N.HOLE_ELL, (0.042, 0.084),
             (HolePart("box", (0.021, _ARM), (0.0035, -0.0035)),
              HolePart("box", (_ARM, _ARM), (-0.0105, 0.0105)))),
)  # fmt: skip
"""Every opening of the board, in ``N.BOARD_HOLES`` order."""


def _geom(name: str, part: HolePart, x: float, y: float) -> str:
    px, py = x + part.offset_m[0], y + part.offset_m[1]
    if part.kind == "cylinder":
        g = f'type="cylinder" size="{_f(part.size[0])} 0.0005"'
    elif part.kind == "box":
        g = f'type="box" size="{_f(*part.size)} 0.0005"'
    else:
        g = 'type="mesh" mesh="hole_triangle"'
    return f'        <geom name="{name}" {g} pos="{_f(px, py, _INSET_Z_M)}" material="hole"/>'


def board_xml(cfg: SceneConfig) -> str:
    cx, cy, _ = cfg.ws_centre_base_m
    top = BOARD_TOP_Z_M
    plate = PLATE_HALF_SIZE_M
    lines = []
    for h in HOLES:
        x, y = h.centre_m
        for i, part in enumerate(h.parts):
            lines.append(_geom(h.name if i == 0 else f"{h.name}_{i + 1}", part, x, y))
        lines.append(
            f'        <site name="{h.name}" pos="{_f(x, y)} 0" size="0.002" rgba="0 0 0 0"/>'
        )
    hole_xml = "\n".join(lines)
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
