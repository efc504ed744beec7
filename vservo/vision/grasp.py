"""The grasp line of an overhead region (Section 6).

The paper takes "the longest straight line of each polygon ... as the finger orientation and
the center of gravity of the object region as grasping position". Exactly: the two jaws of
the parallel gripper stand **parallel to the longest polygon edge**, one on each side of
the object, and close towards each other **along that edge's normal** (``closing_angle_rad``),
so a 2:1 rectangle is gripped across its short sides' distance and a triangle between one
side and the opposite vertex. The grasp is centred on the region's centre of gravity.

Angles are in the image frame (x right, y down), measured from +x towards +y (clockwise on
the screen), wrapped into (-pi/2, pi/2]: a line has no sense.

A round region (a cylinder seen end on) has no longest edge: its polygon's edges are chords
of equal length in arbitrary directions. A region counts as round when its boundary's
radius from the centre of gravity varies by less than ``round_spread`` (3 %; a regular
hexagon's varies by 4 %, a square's by 10 %) -- then any orientation grasps it, the result
is flagged ``round`` and ``angle_rad`` is 0 (jaws along the image x axis).

Seen from above away from the camera's foot (``nadir_px``: where a vertical line images to
a point), a standing cylinder shows its top and its side: a stadium stretched along the
direction from the nadir by the perspective (21 mm for a 60 mm tall object 0.33 m off the
nadir at 1 m). Given the nadir, the spread is taken of the boundary's distance from a
segment along that direction (its length the stretch: the region's extent along minus
across it) instead of from the centre; a circle is the case of a zero-length segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vservo.vision.ar_shape import ArParams, radius_sequence
from vservo.vision.errors import ShapeError
from vservo.vision.overhead import Region
from vservo.vs.arrays import FloatArray, frozen

__all__ = ["ROUND_SPREAD", "GraspLine", "grasp_line", "grasp_of_region", "long_edge_angles",
           "stretched_spread", "wrap_line_angle"]  # fmt: skip

ROUND_SPREAD = 0.03
"""Std of the boundary radius / its mean below which a region is round."""
_OTHER_DIRECTION_RAD = math.radians(10.0)


@dataclass(frozen=True)
class GraspLine:
    """Where and how the parallel jaws take an object, in the image."""

    angle_rad: float
    """Direction of the jaws (= of the longest edge), in (-pi/2, pi/2]."""
    closing_angle_rad: float
    """Direction the jaws close along (the edge's normal), in (-pi/2, pi/2]."""
    position_px: FloatArray
    """(2,) grasp centre = the region's centre of gravity (x, y)."""
    edge_px: FloatArray
    """(2, 2) end points of the longest edge (zeros when ``round``)."""
    edge_length_px: float
    width_px: float
    """Extent of the region along the closing direction: the opening the jaws need."""
    round: bool
    """No longest edge: any orientation grasps; ``angle_rad`` is then 0."""
    runner_up_ratio: float
    """Longest edge of another direction (> 10 deg off) / the longest: near 1 means two
    orientations grasp equally (a square)."""


def wrap_line_angle(angle_rad: float) -> float:
    """A line direction wrapped into (-pi/2, pi/2]."""
    a = math.remainder(float(angle_rad), math.pi)  # [-pi/2, pi/2]
    return math.pi / 2 if a <= -math.pi / 2 else a


def _width(points: FloatArray, closing_rad: float) -> float:
    n = np.array([math.cos(closing_rad), math.sin(closing_rad)])
    s = points @ n
    return float(s.max() - s.min())


def stretched_spread(outline: FloatArray, centre: FloatArray, nadir: FloatArray | None) -> float:
    """Std / mean of the distance of the boundary points (M, 2) from the segment through
    ``centre`` (2,) along the direction from ``nadir`` (2,) that the perspective stretches a
    standing round object by (the radius from the centre when ``nadir`` is None or under
    it)."""
    rel = outline - centre
    d = None if nadir is None else centre - np.asarray(nadir, float)
    if d is None or float(np.hypot(d[0], d[1])) < 1.0:
        r = np.hypot(rel[:, 0], rel[:, 1])
        return float(r.std() / r.mean())
    e = d / float(np.hypot(d[0], d[1]))
    along = rel @ e
    across = rel @ np.array([-e[1], e[0]])
    half = 0.5 * max(0.0, float(np.ptp(along) - np.ptp(across)))
    dist = np.hypot(along - np.clip(along, -half, half), across)
    return float(dist.std() / dist.mean())


def grasp_line(
    polygon_px: npt.ArrayLike,
    centre_px: npt.ArrayLike,
    contour_px: npt.ArrayLike | None = None,
    round_spread: float = ROUND_SPREAD,
    nadir_px: npt.ArrayLike | None = None,
) -> GraspLine:
    """The grasp of a region from its polygon (K >= 3, 2) and centre of gravity (2,); the
    boundary ``contour_px`` (M, 2), when given, decides roundness (allowing for the
    perspective's stretch away from ``nadir_px`` (2,), when given) and the width (else the
    polygon does, and a region is never round)."""
    poly = np.asarray(polygon_px, dtype=np.float64)
    centre = np.asarray(centre_px, dtype=np.float64).reshape(2)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
        raise ShapeError(f"a polygon needs (K >= 3, 2) vertices, got shape {poly.shape}")
    outline = poly if contour_px is None else np.asarray(contour_px, dtype=np.float64)
    is_round = False
    if contour_px is not None and len(outline) >= 8:
        if nadir_px is None:
            r = radius_sequence(outline, centre, ArParams())
            is_round = bool(r.std() < round_spread * r.mean())
        else:
            nadir = np.asarray(nadir_px, dtype=np.float64)
            is_round = stretched_spread(outline, centre, nadir) < round_spread
    edges = np.roll(poly, -1, axis=0) - poly
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    i = int(np.argmax(lengths))
    if not lengths[i] > 0.0:
        raise ShapeError("the polygon has no edge of non-zero length")
    angles = np.arctan2(edges[:, 1], edges[:, 0])
    diff = np.abs(np.remainder(angles - angles[i] + np.pi / 2, np.pi) - np.pi / 2)
    others = lengths[diff > _OTHER_DIRECTION_RAD]
    runner_up = float(others.max() / lengths[i]) if len(others) else 0.0
    if is_round:
        angle, edge, length = 0.0, np.zeros((2, 2)), 0.0
    else:
        angle = wrap_line_angle(float(angles[i]))
        edge = np.stack([poly[i], poly[(i + 1) % len(poly)]])
        length = float(lengths[i])
    closing = wrap_line_angle(angle + math.pi / 2)
    return GraspLine(
        angle_rad=angle,
        closing_angle_rad=closing,
        position_px=frozen(centre),
        edge_px=frozen(edge),
        edge_length_px=length,
        width_px=_width(outline, closing),
        round=is_round,
        runner_up_ratio=runner_up,
    )


def long_edge_angles(polygon: npt.ArrayLike, ratio: float = 0.9) -> list[float]:
    """The directions (rad, (-pi/2, pi/2]) of the polygon's (K, 2) edges at least ``ratio``
    times the longest, the longest first, one per direction (10 deg apart): the other
    equally good grasps of a square (two) or an equilateral triangle (three)."""
    poly = np.asarray(polygon, dtype=np.float64)
    edges = np.roll(poly, -1, axis=0) - poly
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    out: list[float] = []
    for i in np.argsort(-lengths):
        if lengths[i] < ratio * lengths.max() or not lengths[i] > 0.0:
            break
        a = wrap_line_angle(float(math.atan2(edges[i, 1], edges[i, 0])))
        if all(abs(math.remainder(a - b, math.pi)) > _OTHER_DIRECTION_RAD for b in out):
            out.append(a)
    return out


def grasp_of_region(region: Region, round_spread: float = ROUND_SPREAD,
                    nadir_px: npt.ArrayLike | None = None) -> GraspLine:  # fmt: skip
    """:func:`grasp_line` of a segmented overhead region."""
    return grasp_line(region.polygon_px, region.centre_px, region.contour_px, round_spread,
                      nadir_px)  # fmt: skip
