"""Section 8's image features of one camera: the board's edges, the hole's and the held
cylinder's lower half-ellipses, and their projectively compatible tangent points.

* *Board.* The plate's top face (:func:`vservo.vision.board.find_plate`): its far and near
  edges as lines, their meeting point (the vanishing point of the board's long edges) and
  the homography plate frame -> image from the fixture's drawing (a rectangle of known
  size). The near edge is the paper's "bottom boundary line" (Fig. 11(a)).
* *Hole.* Where the hole chosen in Section 7 lies on the plate (plate frame, metres) and
  its radius give, through the homography, the ellipse it images to: the search window
  and the size sought; the lower half-ellipse found there (:mod:`.half_ellipse`) gives the
  hole's tangent point (Fig. 11(b)).
* *Peg.* The caller predicts where the bottom face images (the hand pose and the grasp
  through the calibrated M) and gives its outline; the lower half of the silhouette found
  there gives the peg's tangent point (Fig. 11(c)).

Tangent points are taken for the board's long edges, either through their vanishing
point (``rule="vanishing"``, the default: exact under perspective, measured ~0.1 px from
the true projection on the cell's images) or as the paper does, the near edge translated
keeping its image orientation (``rule="parallel"``: off by 0.2-0.7 px in x where the
edges converge).

Beyond the paper, ``rule="centre"`` takes the ellipse's centre instead (the image of the
circle's centre, to ~0.1 px at these sizes): the tangent point of a face that is not
parallel to the board slides along the rim -- seen 24 deg from above, a peg tilted 5 deg
in the jaws (measured on the live cell) puts it 3.5 mm beside the face's centre, and the
servo aligns the wrong points; the centres correspond whatever the tilt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
import numpy.typing as npt

from vservo.vision.edges import EdgeParams, edge_points
from vservo.vision.errors import VisionError
from vservo.vision.half_ellipse import (
    Ellipse,
    EllipseSearch,
    HalfEllipse,
    ShapePrior,
    find_lower_half_ellipse,
    tangent_point,
)
from vservo.vs.arrays import FloatArray, frozen

__all__ = ["TANGENT_RULES", "PlateLines", "TangentFeature", "TangentRule", "hole_feature",
           "peg_feature", "plate_lines", "predicted_ellipse", "window_of"]  # fmt: skip

TangentRule = Literal["vanishing", "parallel", "centre"]
DEFAULT_EDGES = EdgeParams()
PEG_MIN_COVERAGE = 0.35
"""Of the peg's lower half, what must be seen: where its silhouette's bottom runs along the
plate's far edge (a peg 15-20 mm over a hole of the far row) the edge's points are left
out, and 47 % was measured on the live cell; the fit leans on the predicted shape."""
TANGENT_RULES: tuple[TangentRule, ...] = ("vanishing", "parallel", "centre")


@dataclass(frozen=True)
class PlateLines:
    """The plate's top face in one image."""

    corners_px: FloatArray
    """(4, 2) far left, far right, near right, near left."""
    far_h: FloatArray
    """(3,) the far edge as a homogeneous line (x, y, 1) . l = 0."""
    near_h: FloatArray
    """(3,) the near edge (the paper's bottom boundary line)."""
    vanishing_h: FloatArray
    """(3,) where the two meet (homogeneous; last coordinate ~0 when nearly parallel)."""
    plate_to_image: FloatArray
    """(3, 3) plate frame (x, y, 1) metres -> image (x, y, 1)."""

    def direction(self) -> FloatArray:
        """(3,) the near edge's direction as a point at infinity."""
        a, b, _ = self.near_h
        d = np.array([b, -a, 0.0])
        return d if d[0] >= 0 else -d

    def project(self, plate_m: npt.ArrayLike) -> FloatArray:
        """(K, 2) image points of plate-frame points (K, 2)."""
        p = np.asarray(plate_m, float).reshape(-1, 2)
        h = np.column_stack([p, np.ones(len(p))]) @ self.plate_to_image.T
        return h[:, :2] / h[:, 2:3]


def plate_lines(corners_px: npt.ArrayLike, plate_size_m: tuple[float, float]) -> PlateLines:
    """:class:`PlateLines` from the four corners of :func:`find_plate` and the plate's
    (x, y) size (x: the short edges, towards the camera)."""
    c = np.asarray(corners_px, float).reshape(4, 2)
    hom = np.column_stack([c, np.ones(4)])
    far = np.cross(hom[0], hom[1])
    near = np.cross(hom[3], hom[2])
    far, near = far / np.linalg.norm(far[:2]), near / np.linalg.norm(near[:2])
    v = np.cross(far, near)
    v = v / np.linalg.norm(v)
    X, Y = plate_size_m
    plate = np.array([[-X / 2, -Y / 2], [-X / 2, Y / 2], [X / 2, Y / 2], [X / 2, -Y / 2]])
    H = cv2.getPerspectiveTransform(plate.astype(np.float32), c.astype(np.float32))
    return PlateLines(frozen(c), frozen(far), frozen(near), frozen(v), frozen(np.asarray(H)))


@dataclass(frozen=True)
class TangentFeature:
    """One half-ellipse and its tangent point in one image."""

    tangent_px: FloatArray
    """(2,) the tangent point (x, y)."""
    half: HalfEllipse
    window: tuple[int, int, int, int]
    """(x0, y0, x1, y1) searched."""
    rule: TangentRule


def window_of(outline_px: npt.ArrayLike, margin_px: float, shape_hw: tuple[int, int]
              ) -> tuple[int, int, int, int]:  # fmt: skip
    """(x0, y0, x1, y1) the bounding box of ``outline_px`` (K, 2) grown by ``margin_px``,
    clipped to the image; :class:`VisionError` when nothing of it is inside."""
    p = np.asarray(outline_px, float).reshape(-1, 2)
    h, w = shape_hw
    x0, y0 = (math.floor(v - margin_px) for v in p.min(axis=0))
    x1, y1 = (math.ceil(v + margin_px) + 1 for v in p.max(axis=0))
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    if x1 - x0 < 8 or y1 - y0 < 8:
        raise VisionError(f"the expected outline {np.round(p.mean(axis=0), 1).tolist()} px is "
                          f"outside the {w} x {h} image")
    return x0, y0, x1, y1


def _tangent(half: HalfEllipse, plate: PlateLines, rule: TangentRule) -> FloatArray:
    if rule == "centre":
        return np.asarray(half.ellipse.centre_px, float)
    v = plate.vanishing_h if rule == "vanishing" else plate.direction()
    return tangent_point(half.ellipse, v)


def predicted_ellipse(outline_px: npt.ArrayLike) -> Ellipse:
    """The ellipse through a predicted outline (K, 2) (K >= 5 points of the projected
    circle), by ``cv2.fitEllipse``: exact for the points of a projected circle."""
    p = np.asarray(outline_px, np.float32).reshape(-1, 2)
    (cx, cy), (w, h), ang = cv2.fitEllipse(p)
    a, b, th = w / 2, h / 2, math.radians(ang)
    if b > a:
        a, b, th = b, a, th + math.pi / 2
    return Ellipse((float(cx), float(cy)), float(a), float(b), math.remainder(th, math.pi))


def _search(outline_px: FloatArray, size_tol: float, min_coverage: float = 0.5) -> EllipseSearch:
    """The size sought from a predicted outline (K, 2): its semi-axes +- ``size_tol``, and
    its shape as the fit's prior."""
    e = predicted_ellipse(outline_px)
    ratio = e.b_px / e.a_px
    return EllipseSearch(
        a_range_px=(e.a_px * (1 - size_tol), e.a_px * (1 + size_tol)),
        b_over_a_range=(max(0.05, ratio * (1 - 2 * size_tol)),
                        min(0.98, ratio * (1 + 2 * size_tol))),
        prior=ShapePrior(e),
        min_coverage=min_coverage,
    )


def hole_feature(
    gray: npt.ArrayLike,
    plate: PlateLines,
    centre_plate_m: npt.ArrayLike,
    radius_m: float,
    rule: TangentRule = "vanishing",
    edges: EdgeParams = DEFAULT_EDGES,
    size_tol: float = 0.2,
) -> TangentFeature:
    """The round hole at ``centre_plate_m`` (2,) of ``radius_m``: its lower half-ellipse
    near where the plate's homography puts it, and its tangent point."""
    img = np.asarray(gray)
    t = np.linspace(0.0, 2.0 * math.pi, 72, endpoint=False)
    c = np.asarray(centre_plate_m, float).reshape(2)
    circle = c + radius_m * np.column_stack([np.cos(t), np.sin(t)])
    outline = plate.project(circle)
    margin = 0.25 * float(np.ptp(outline[:, 0])) + 4.0
    win = window_of(outline, margin, img.shape[:2])
    half = find_lower_half_ellipse(edge_points(img, win, edges), _search(outline, size_tol))
    return TangentFeature(frozen(_tangent(half, plate, rule)), half, win, rule)


def peg_feature(
    gray: npt.ArrayLike,
    plate: PlateLines,
    predicted_outline_px: npt.ArrayLike,
    rule: TangentRule = "vanishing",
    edges: EdgeParams = DEFAULT_EDGES,
    size_tol: float = 0.08,
    margin_px: float | None = None,
    exclude: Ellipse | None = None,
    exclude_px: float = 2.0,
) -> TangentFeature:
    """The held cylinder's bottom face near ``predicted_outline_px`` (K, 2) (the face's
    circle as the calibration projects it): the silhouette's lower half-ellipse and its
    tangent point. Only the part of the window below the predicted centre's row minus half
    the outline's height is searched: the fingers and the hand are above it. Edge points
    within ``exclude_px`` of ``exclude`` (the hole's ellipse) are left out: near the
    board the hole's rim lies in the window, and its size is the peg's but for the
    clearance (``size_tol`` 8 %: the prediction's size is the calibration's, good to ~2 %;
    at 15 % the large hole's rim, 12 % larger than the large peg, was taken for it). So
    are those on the plate's far and near edges (a straight edge tangent to the
    silhouette's bottom, as the far edge is when a peg over the far row is seen against
    it, pulls the fit's minor axis by 40 %)."""
    img = np.asarray(gray)
    outline = np.asarray(predicted_outline_px, float).reshape(-1, 2)
    m = (0.35 * float(np.ptp(outline[:, 0])) + 4.0) if margin_px is None else margin_px
    x0, y0, x1, y1 = window_of(outline, m, img.shape[:2])
    top = math.floor(float(outline[:, 1].mean()) - 0.5 * float(np.ptp(outline[:, 1])) - m / 2)
    win = (x0, max(y0, top), x1, y1)
    pts = edge_points(img, win, edges)
    if exclude is not None and len(pts):
        pts = pts.subset(exclude.distance_px(pts.xy_px) > exclude_px)
    for line in (plate.far_h, plate.near_h):
        if len(pts):
            off = np.abs(pts.xy_px @ line[:2] + line[2])
            along = np.abs(pts.normal @ line[:2]) > 0.9
            pts = pts.subset(~((off <= exclude_px) & along))
    half = find_lower_half_ellipse(pts, _search(outline, size_tol, PEG_MIN_COVERAGE))
    return TangentFeature(frozen(_tangent(half, plate, rule)), half, win, rule)
