"""Where and how the hand takes an object seen from above (Section 6).

The paper grasps "at an a priori specified height (Z-coordinate) with the fingers horizontal
to the ground plane"; "the longest straight line of each polygon ... as the finger
orientation and the center of gravity of the object region as grasping position". In the
base frame (metres), from one overhead region and the overhead calibration:

1. The region's polygon and centre of gravity are mapped onto the plane of the grasp
   height (:meth:`~vservo.calib.overhead.OverheadCalibration.to_plane`); the grasp line's
   image direction becomes the fingers' direction ``u`` on the table (a round region has
   none: then the direction from the arm's base, and turns of it, are tried).
2. The fingers point along ``u``, horizontally; the jaws close along ``n = u x Z``; the tool
   frame is (x, y, z) = (n x u = +Z, n, u): the palm's marker rod points up, clear of the
   table.
3. Along ``n`` the jaws are centred on the middle of the object's extent, not on its centre
   of gravity: the two jaws are coupled (they close symmetrically about the hand axis), so a
   grasp centred on the centre of gravity of a triangle would push it sideways by a sixth
   of its height before the second jaw touches.
4. Along ``u`` the finger tips stand ``tip_beyond_m`` past the object's far side, unless
   the palm would then come nearer than ``palm_gap_m`` to the near side (an object longer
   than the fingers): then the palm keeps that gap and the tips stop inside the object.
5. The hand comes down vertically, so everything it covers from above -- the fingers at
   the approach opening, the palm and the wrist behind them -- must be free of the other
   regions (rasterised at 1 mm); each direction whose footprint meets one is left out, and
   the reason kept.

:func:`grasp_candidates` returns the free grasps, the one with the wrist nearest the arm's
base first (``u`` pointing away from the base); the arm driver decides what it can reach.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from protocol.messages import OverheadRegion
from vservo.calib.overhead import OverheadCalibration
from vservo.cell.handling import GRASP, GraspSpec, matrix_quat
from vservo.errors import GraspError
from vservo.vision.grasp import long_edge_angles
from vservo.vs.arrays import FloatArray, frozen

__all__ = ["FOOTPRINT_MARGIN_M", "GraspPlan", "SeenRegion", "footprint", "grasp_candidates",
           "plans_on_table", "table_directions"]  # fmt: skip

_Z = np.array([0.0, 0.0, 1.0])
_ROUND_TURNS_DEG = (0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0)
"""Directions tried for a round region, from the radial one."""
FOOTPRINT_MARGIN_M = 0.008
_OTHERS_HEIGHT_M = 0.03
SEEN_EDGE_RATIO = 0.7
"""Edges of the seen polygon at least this fraction of the longest give grasp directions too:
the overhead camera sees a square cuboid's side in perspective, so its polygon is a
rectangle of side ratio 0.71-0.8 away from the image centre (measured on 12 scattered
layouts; at 0.9 only one of its two grasps was offered, and two trials of the inspection
experiment found both senses of that one blocked). A direction across a side too wide for
the jaws is refused by the plan, not here."""
"""The plane the other regions are mapped onto: half the tallest object's height."""


@dataclass(frozen=True)
class SeenRegion:
    """What the grasp needs of an overhead region (image pixels: x right, y down)."""

    centre_px: FloatArray
    """(2,) centre of gravity."""
    polygon_px: FloatArray
    """(K, 2) its polygon."""
    grasp_angle_rad: float
    round: bool
    area_px: float
    mean_uv: FloatArray
    """(2,) its mean chroma (U, V centred at 0)."""

    @classmethod
    def of(cls, r: OverheadRegion) -> SeenRegion:
        return cls(frozen(np.array(r.centre_px, float)), frozen(np.array(r.polygon_px, float)),
                   float(r.grasp_angle_rad), bool(r.round), float(r.area_px),
                   frozen(np.array(r.mean_yuv[1:], float)))  # fmt: skip


@dataclass(frozen=True)
class GraspPlan:
    """One way to take the object (base frame, metres)."""

    tip_base_m: FloatArray
    """(3,) the hand tip at the grasp."""
    quat_tip_base: FloatArray
    """(4,) the hand's orientation (w, x, y, z): fingers along ``u``, jaws along ``n``."""
    u_base: FloatArray
    """(3,) the fingers' direction, horizontal."""
    n_base: FloatArray
    """(3,) the jaws' closing direction, horizontal."""
    centre_base_m: FloatArray
    """(3,) the region's centre of gravity on the grasp plane."""
    width_m: float
    """The object's extent across the jaws: the width they should close to."""
    length_m: float
    """Its extent along the fingers."""
    opening_m: float
    """The jaws' opening while they come down."""
    overlap_m: float
    """How much of the object the fingers cover along their length."""
    turn_deg: float
    """The fingers' direction from the one the image gave (0 or 180; round: any)."""

    def above(self, dz_m: float) -> FloatArray:
        """(3,) the hand tip ``dz_m`` above the grasp."""
        return self.tip_base_m + np.array([0.0, 0.0, dz_m])


def _direction(cal: OverheadCalibration, centre_px: np.ndarray, a: float, z: float) -> np.ndarray:
    """(3,) the table direction of the image direction ``a`` (rad) at ``centre_px``."""
    pts = centre_px + np.array([[0.0, 0.0], [20.0 * math.cos(a), 20.0 * math.sin(a)]])
    b = cal.to_plane(pts, z)
    d = b[1] - b[0]
    return np.array([d[0], d[1], 0.0]) / float(np.linalg.norm(d))


def _rect(tip: np.ndarray, u: np.ndarray, n: np.ndarray, a0: float, a1: float, b0: float,
          b1: float) -> np.ndarray:  # fmt: skip
    """(4, 2) corners of tip + s u + t n for s in [a0, a1], t in [b0, b1]."""
    c = [tip + s * u + t * n for s, t in ((a0, b0), (a1, b0), (a1, b1), (a0, b1))]
    return np.array([p[:2] for p in c])


def footprint(plan: GraspPlan, spec: GraspSpec = GRASP,
              margin_m: float = FOOTPRINT_MARGIN_M) -> list[np.ndarray]:  # fmt: skip
    """The hand seen from above at ``plan``'s grasp: the two fingers at the approach
    opening, the palm behind them and the wrist behind the palm, each (4, 2) corners
    (x, y), grown by a safety margin."""
    m = margin_m
    tip, u, n = plan.tip_base_m, plan.u_base, plan.n_base
    half = 0.5 * plan.opening_m
    w = spec.finger_width_m
    L = spec.finger_length_m
    fingers = [_rect(tip, u, n, -L, m, s * half, s * (half + w + m)) for s in (1.0, -1.0)]
    back = -L - spec.palm_depth_m
    palm = _rect(tip, u, n, back, -L, -0.5 * spec.palm_width_m - m, 0.5 * spec.palm_width_m + m)
    wrist = _rect(tip, u, n, -spec.hand_reach_m, back, -0.5 * spec.wrist_width_m - m,
                  0.5 * spec.wrist_width_m + m)  # fmt: skip
    return [*fingers, palm, wrist]


def _hits(parts: list[np.ndarray], others: list[np.ndarray]) -> bool:
    """Whether any footprint part overlaps any other region (polygons (K, 2), metres),
    by rasterising both at 1 mm over their common bounding box."""
    if not others:
        return False
    pts = np.vstack(parts)
    lo = pts.min(axis=0) - 0.001
    hi = pts.max(axis=0) + 0.001
    shape = (math.ceil((hi[1] - lo[1]) / 0.001) + 1,
             math.ceil((hi[0] - lo[0]) / 0.001) + 1)  # fmt: skip
    hand = np.zeros(shape, np.uint8)
    cv2.fillPoly(hand, [np.round((p - lo) / 0.001).astype(np.int32) for p in parts], 1)
    other = np.zeros(shape, np.uint8)
    cv2.fillPoly(other, [np.round((p - lo) / 0.001).astype(np.int32) for p in others], 1)
    return bool(np.any(hand & other))


def _plan(seen_poly: np.ndarray, c: np.ndarray, u: np.ndarray, z: float, turn: float,
          spec: GraspSpec) -> GraspPlan:  # fmt: skip
    n = np.cross(u, _Z)
    rel = seen_poly - c[:2]
    along = rel @ u[:2]
    across = rel @ n[:2]
    far, near = float(along.max()), float(-along.min())
    width = float(across.max() - across.min())
    mid = 0.5 * float(across.max() + across.min())
    if width + 2.0 * spec.clearance_m > spec.max_opening_m:
        raise GraspError(f"the object is {1e3 * width:.0f} mm wide across the jaws; they open "
                         f"{1e3 * spec.max_opening_m:.0f} mm with "
                         f"{1e3 * spec.clearance_m:.0f} mm to spare each side")  # fmt: skip
    s_tip = min(far + spec.tip_beyond_m, spec.finger_length_m - spec.palm_gap_m - near)
    overlap = min(s_tip, far) + near
    if overlap < spec.min_overlap_m:
        raise GraspError(f"the fingers would cover {1e3 * overlap:.0f} mm of the object "
                         f"({1e3 * (far + near):.0f} mm long along them), at least "
                         f"{1e3 * spec.min_overlap_m:.0f} mm are needed")  # fmt: skip
    tip = np.array([c[0], c[1], z]) + s_tip * u + mid * n
    R = np.column_stack([np.cross(n, u), n, u])
    return GraspPlan(
        tip_base_m=frozen(tip), quat_tip_base=frozen(matrix_quat(R)), u_base=frozen(u),
        n_base=frozen(n), centre_base_m=frozen(np.array([c[0], c[1], z])), width_m=width,
        length_m=far + near, opening_m=width + 2.0 * spec.clearance_m, overlap_m=overlap,
        turn_deg=turn,
    )  # fmt: skip


def table_directions(centre_base_m: np.ndarray, edges: Sequence[np.ndarray] | None
                     ) -> list[tuple[float, np.ndarray]]:  # fmt: skip
    """The fingers' directions to try, as (turn from the first, (3,) unit vector): both
    senses of each of ``edges`` (the longest edge's direction, then those of edges as long:
    a square's other side), the one pointing away from the arm's base first; for a round
    object (``edges`` None) the direction from the base and turns of it up to +-90 deg."""
    c = np.asarray(centre_base_m, float)
    if edges is None:
        radial = np.array([c[0], c[1], 0.0]) / float(np.hypot(c[0], c[1]))
        out = []
        for t in _ROUND_TURNS_DEG:
            a = math.radians(t)
            out.append((t, np.array([radial[0] * math.cos(a) - radial[1] * math.sin(a),
                                     radial[0] * math.sin(a) + radial[1] * math.cos(a), 0.0])))
        return out
    dirs: list[tuple[float, np.ndarray]] = []
    first = None
    for e in edges:
        u = np.array([e[0], e[1], 0.0]) / float(np.hypot(e[0], e[1]))
        if u[:2] @ c[:2] < 0.0:
            u = -u
        if first is None:
            first = u
        turn = math.degrees(math.atan2(float(np.cross(first, u)[2]), float(first @ u)))
        dirs += [(round(turn, 1), u), (round(turn + 180.0, 1), -u)]
    return sorted(dirs, key=lambda d: -float(d[1][:2] @ c[:2]))


def plans_on_table(
    outline_base_m: np.ndarray,
    centre_base_m: np.ndarray,
    directions: list[tuple[float, np.ndarray]],
    others_base_m: list[np.ndarray],
    z_base_m: float,
    spec: GraspSpec = GRASP,
    margin_m: float = FOOTPRINT_MARGIN_M,
) -> tuple[list[GraspPlan], list[str]]:
    """The grasps of an object with ``outline_base_m`` (K, 2) and centre (2,) on the table,
    one per direction whose hand footprint misses ``others_base_m`` (each (K, 2)); and why
    each other direction was left out. ``margin_m``: how far the hand's footprint is grown."""
    out: list[GraspPlan] = []
    why: list[str] = []
    for turn, u in directions:
        try:
            plan = _plan(outline_base_m, np.asarray(centre_base_m, float), u, z_base_m, turn,
                         spec)  # fmt: skip
        except GraspError as exc:
            why.append(f"fingers at {turn:+.0f} deg: {exc}")
            continue
        if _hits(footprint(plan, spec, margin_m), others_base_m):
            why.append(f"fingers at {turn:+.0f} deg: the hand would come down on another object")
            continue
        out.append(plan)
    return out, why


def grasp_candidates(
    seen: SeenRegion,
    others: Sequence[SeenRegion],
    cal: OverheadCalibration,
    spec: GraspSpec = GRASP,
) -> list[GraspPlan]:
    """The free grasps of ``seen`` among ``others``, the wrist nearest the base first.

    Raises :class:`GraspError` naming each direction's reason when none is free (the
    object too wide for the jaws, too long for the fingers, the hand's footprint on
    another region)."""
    z = cal.table_z_base_m + spec.height_m
    poly = cal.to_plane(seen.polygon_px, z)
    c = cal.to_plane(seen.centre_px, z)
    if seen.round:
        edges = None
    else:  # the service's grasp line first, then any other edge as long
        angles = [seen.grasp_angle_rad] + [
            a for a in long_edge_angles(seen.polygon_px, SEEN_EDGE_RATIO)
            if abs(math.remainder(a - seen.grasp_angle_rad, math.pi)) > math.radians(10.0)]
        edges = [_direction(cal, seen.centre_px, a, z) for a in angles]
    dirs = table_directions(c, edges)
    other_polys = [cal.to_plane(o.polygon_px, cal.table_z_base_m + _OTHERS_HEIGHT_M)
                   for o in others]  # fmt: skip
    out, why = plans_on_table(poly, c, dirs, other_polys, z, spec)
    if not out:
        raise GraspError("no free grasp: " + "; ".join(why))
    return out
