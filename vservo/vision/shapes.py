"""The synthetic shape set: outlines of the test shapes and their binary masks at any pose.

Outlines are closed polygons in shape units, centred on their centre of gravity; the set is
the brief's generic shapes (circle, square, rectangle 2:1, equilateral triangle, regular
hexagon, cross, L) plus the cell's own outlines that are not among them (the board's
rectangular hole 33 x 48 mm, the flat cuboid peg 40 x 25 mm, the block 100 x 40 mm:
``sim_robot/scene/board.py``, ``objects.py``; the cell's circles, square and triangle are the
generic ones). :func:`render_mask` draws one as a camera pixel grid sees it: a pixel is
inside when the shape covers at least half of it (drawn 8 x 8 times finer with sub-pixel
vertices, then averaged; ``cv2.fillPoly`` alone fills every pixel its edges touch and makes
a shape ~0.6 px too large all round). A new scale, angle or offset is thus a genuinely
re-sampled mask, not a warped copy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

import cv2
import numpy as np

from vservo.vs.arrays import FloatArray

__all__ = ["SHAPES", "equivalent_diameter", "outline", "render_mask"]

_CIRCLE_VERTICES = 720
_SUBPIXEL_BITS = 4
_SUPERSAMPLE = 8


def _regular(n: int, phase_rad: float = 0.0) -> FloatArray:
    a = phase_rad + 2.0 * np.pi * np.arange(n) / n
    return np.column_stack([np.cos(a), np.sin(a)])


def _rectangle(w: float, h: float) -> FloatArray:
    return 0.5 * np.array([[-w, -h], [w, -h], [w, h], [-w, h]], dtype=np.float64)


def _cross(arm: float) -> FloatArray:
    """Plus sign of unit half-span and arm half-width ``arm``."""
    a = arm
    return np.array(
        [[a, -1], [a, -a], [1, -a], [1, a], [a, a], [a, 1], [-a, 1], [-a, a], [-1, a],
         [-1, -a], [-a, -a], [-a, -1]], dtype=np.float64,
    )  # fmt: skip


def _ell() -> FloatArray:
    """An L of 2 x 3 units with bars 1 unit wide."""
    return np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 3], [0, 3]], dtype=np.float64)


def _centred(p: FloatArray) -> FloatArray:
    """The outline moved so that its area centroid is at the origin (shoelace formula)."""
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    a = 0.5 * cross.sum()
    c = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * a)
    q = p - c
    q.flags.writeable = False
    return q


SHAPES: Mapping[str, FloatArray] = MappingProxyType({
    "circle": _centred(_regular(_CIRCLE_VERTICES)),
    "square": _centred(_rectangle(1.0, 1.0)),
    "rectangle_2to1": _centred(_rectangle(2.0, 1.0)),
    "triangle": _centred(_regular(3, np.pi / 2)),
    "hexagon": _centred(_regular(6)),
    "cross": _centred(_cross(1.0 / 3.0)),
    "ell": _centred(_ell()),
    "hole_rectangle": _centred(_rectangle(48.0, 33.0)),
    "peg_cuboid_flat": _centred(_rectangle(40.0, 25.0)),
    "block": _centred(_rectangle(100.0, 40.0)),
})  # fmt: skip
"""Name -> outline (K, 2), counter-clockwise in a y-up frame, centroid at the origin."""


def outline(name: str) -> FloatArray:
    """The outline (K, 2) of shape ``name``; KeyError naming the valid ones."""
    try:
        return SHAPES[name]
    except KeyError:
        raise KeyError(f"unknown shape {name!r}; valid: {', '.join(SHAPES)}") from None


def equivalent_diameter(points: FloatArray) -> float:
    """Diameter of the circle of the same area as the polygon ``points`` (K, 2)."""
    x, y = points[:, 0], points[:, 1]
    area = 0.5 * abs(float((x * np.roll(y, -1) - np.roll(x, -1) * y).sum()))
    return 2.0 * math.sqrt(area / math.pi)


def render_mask(
    name: str,
    diameter_px: float,
    angle_rad: float = 0.0,
    offset_px: tuple[float, float] = (0.0, 0.0),
    margin_px: int = 8,
) -> tuple[np.ndarray, FloatArray]:
    """Binary mask of shape ``name`` scaled to an equivalent diameter of ``diameter_px``,
    rotated by ``angle_rad`` (image frame: x right, y down) about its centroid and moved by
    ``offset_px`` (sub-pixel) from the image centre.

    Returns (mask (H, W) uint8 0/255, the true centroid (2,) in pixels).
    """
    p = outline(name)
    s = diameter_px / equivalent_diameter(p)
    c, sn = math.cos(angle_rad), math.sin(angle_rad)
    q = (p * s) @ np.array([[c, sn], [-sn, c]])
    half = float(np.abs(q).max()) + abs(offset_px[0]) + abs(offset_px[1]) + margin_px
    side = 2 * math.ceil(half) + 1
    centre = np.array([side // 2 + offset_px[0], side // 2 + offset_px[1]])
    q = q + centre
    k = _SUPERSAMPLE
    fine = np.zeros((side * k, side * k), np.uint8)
    # fine pixel (i, j) covers coarse pixel (i // k, j // k); coarse pixel centres sit at
    # integer coordinates, so a coarse point x lands at k * x + (k - 1) / 2 in the fine grid
    scale = 1 << _SUBPIXEL_BITS
    pts = np.round((q * k + (k - 1) / 2.0) * scale).astype(np.int32).reshape(1, -1, 2)
    cv2.fillPoly(fine, pts, 1, lineType=cv2.LINE_8, shift=_SUBPIXEL_BITS)
    cover = cv2.resize(fine.astype(np.float32), (side, side), interpolation=cv2.INTER_AREA)
    mask = np.where(cover >= 0.5 - 1e-6, 255, 0).astype(np.uint8)
    return mask, centre.astype(np.float64)
