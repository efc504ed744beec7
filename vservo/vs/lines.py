"""3D lines and camera rays (paper Sections 5 and 10).

* :class:`Line`, and how far apart two lines are: :func:`line_angle_deg`,
  :func:`line_distance_at`, :func:`line_closest_distance`;
* Section 5 :func:`optical_axis` -- the estimated axis through the two points where the
  plane servo brought the hand tip to the image centre;
* :func:`principal_ray` (the true optical axis) and :func:`back_project_ray` (the ray of
  one pixel) of a camera M, to compare the estimate with;
* Section 10 :func:`triangulate` -- the look-and-move baseline: where the rays of k >= 2
  cameras meet, in the least-squares sense.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vservo.vs.arrays import FloatArray, as_point3, frozen
from vservo.vs.exceptions import GeometryError
from vservo.vs.linalg import DEFAULT_MAX_CONDITION, condition_number
from vservo.vs.projection import normalize_projection

__all__ = [
    "Line",
    "back_project_ray",
    "line_angle_deg",
    "line_closest_distance",
    "line_distance_at",
    "optical_axis",
    "principal_ray",
    "triangulate",
]


@dataclass(frozen=True)
class Line:
    """3D line ``point + t * direction``; ``direction`` is a unit (3,) vector."""

    point: FloatArray
    direction: FloatArray

    def __post_init__(self) -> None:
        p = as_point3(self.point, "line point")
        d = as_point3(self.direction, "line direction")
        nd = float(np.linalg.norm(d))
        if not nd > 0.0:
            raise GeometryError("line direction must be non-zero")
        object.__setattr__(self, "point", frozen(p))
        object.__setattr__(self, "direction", frozen(d / nd))

    def at(self, t: float) -> FloatArray:
        """(3,) point at parameter ``t`` [m along the line]."""
        return np.asarray(self.point + t * self.direction, dtype=np.float64)

    def closest_point(self, X: npt.ArrayLike) -> FloatArray:
        """(3,) foot of the perpendicular from ``X`` (3,) onto the line."""
        Xp = as_point3(X, "X")
        return self.at(float((Xp - self.point) @ self.direction))

    def distance_to_point(self, X: npt.ArrayLike) -> float:
        """Perpendicular distance of ``X`` (3,) from the line."""
        Xp = as_point3(X, "X")
        return float(np.linalg.norm(Xp - self.closest_point(Xp)))


def optical_axis(P1: npt.ArrayLike, P2: npt.ArrayLike) -> Line:
    """Estimated optical axis through the two servoed points (Section 5).

    ``P1``, ``P2`` (3,) are where the hand tip reached the image centre on the planes
    X = X1 and X = X2. The line starts at P1 and points towards P2.
    """
    a = as_point3(P1, "P1")
    b = as_point3(P2, "P2")
    d = b - a
    if not float(np.linalg.norm(d)) > 0.0:
        raise GeometryError("optical_axis needs two distinct points; P1 == P2")
    return Line(point=a, direction=d)


def line_angle_deg(l1: Line, l2: Line) -> float:
    """Angle between two (undirected) lines in degrees, in [0, 90]."""
    c = abs(float(l1.direction @ l2.direction))
    s = float(np.linalg.norm(np.cross(l1.direction, l2.direction)))
    # atan2 keeps precision for nearly parallel lines, where arccos(c) does not.
    return float(np.degrees(np.arctan2(s, c)))


def line_distance_at(l1: Line, l2: Line, X: npt.ArrayLike) -> float:
    """Distance between the lines *measured at the point of l1 nearest X*.

    That point A is the foot of X on ``l1``; the result is the perpendicular distance from
    A to ``l2``. This is the error that matters when an object is carried along the
    estimated axis ``l1`` to a place near X (e.g. the inspection distance), unlike the
    closest-approach distance (:func:`line_closest_distance`), which can be ~0 for two lines
    that cross far away and diverge where the hand is.
    """
    return l2.distance_to_point(l1.closest_point(X))


def line_closest_distance(l1: Line, l2: Line) -> float:
    """Closest-approach (common perpendicular) distance between two lines."""
    n = np.cross(l1.direction, l2.direction)
    nn = float(np.linalg.norm(n))
    if nn < 1e-12:  # parallel: any point of l1 will do
        return l2.distance_to_point(l1.point)
    return float(abs((l2.point - l1.point) @ n) / nn)


def _camera_centre(Mx: FloatArray) -> FloatArray:
    M3 = Mx[:, :3]
    if abs(np.linalg.det(M3)) < 1e-12 * float(np.linalg.norm(M3)) ** 3:
        raise GeometryError("M[:, :3] is singular: camera centre at infinity (affine camera)")
    return np.asarray(-np.linalg.solve(M3, Mx[:, 3]), dtype=np.float64)


def principal_ray(M: npt.ArrayLike) -> Line:
    """True optical axis of ``M`` (3, 4): through the camera centre along the viewing direction.

    The centre is the null space of M, ``C = -M[:, :3]^-1 m4``. The direction is m3[:3],
    sign-corrected by ``det(M[:, :3])`` so it points to the front whatever sign M carries
    (``v = det(M3) m3``, Hartley & Zisserman 6.2.3). It passes through the principal point
    (cx, cy), which is near but not at the image centre the paper servos to.
    """
    Mx = normalize_projection(M)  # fixes det(M3) > 0, so m3[:3] already points forward
    return Line(point=_camera_centre(Mx), direction=Mx[2, :3])


def back_project_ray(M: npt.ArrayLike, p: npt.ArrayLike) -> Line:
    """Viewing ray of pixel ``p`` (2,): from the camera centre, directed into the scene.

    The ray through :func:`image_center` is what the Section 5 servo actually estimates.
    """
    Mx = normalize_projection(M)
    pp = np.asarray(p, dtype=np.float64)
    if pp.shape != (2,) or not np.all(np.isfinite(pp)):
        raise GeometryError(f"p must be a finite (x, y), got {pp}")
    d = np.linalg.solve(Mx[:, :3], np.array([pp[0], pp[1], 1.0]))
    if float(Mx[2, :3] @ d) < 0.0:  # xi grows along the ray only towards the front
        d = -d
    return Line(point=_camera_centre(Mx), direction=d)


def triangulate(
    Ms: Sequence[npt.ArrayLike],
    ps: Sequence[npt.ArrayLike] | npt.ArrayLike,
    *,
    max_condition: float = DEFAULT_MAX_CONDITION,
) -> FloatArray:
    """Linear least-squares (DLT) 3D point from its images in k >= 2 cameras (Section 10).

    Each camera contributes ``x m3 - m1`` and ``y m3 - m2`` as rows of ``A (X, 1)^T = 0``;
    the inhomogeneous 2k x 3 part is solved by least squares. Every M is first scaled to
    ``||m3[:3]|| = 1`` so each row's algebraic error is depth x pixel error, comparable across
    cameras regardless of how each M was scaled.

    Args:
        Ms: k (3, 4) projection matrices.
        ps: k image points (2,) [px], or a (k, 2) array.

    Returns:
        (3,) point [m].

    Raises:
        GeometryError: fewer than 2 views, count mismatch, non-finite input, or (near)
            parallel rays (condition of the 2k x 3 system above ``max_condition``).
    """
    pts = np.asarray(ps, dtype=np.float64)
    if len(Ms) < 2:
        raise GeometryError(f"triangulation needs at least 2 cameras, got {len(Ms)}")
    if pts.shape != (len(Ms), 2):
        raise GeometryError(f"need one (x, y) per camera: {len(Ms)} cameras, points {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise GeometryError("image points contain non-finite values")
    rows = []
    for M, (x, y) in zip(Ms, pts, strict=True):
        Mx = normalize_projection(M)
        rows.append(x * Mx[2] - Mx[0])
        rows.append(y * Mx[2] - Mx[1])
    A = np.array(rows)
    cond = condition_number(A[:, :3])
    if not cond <= max_condition:
        raise GeometryError(
            f"cannot triangulate: the viewing rays are (nearly) parallel (condition {cond:.3g})"
        )
    X, *_ = np.linalg.lstsq(A[:, :3], -A[:, 3], rcond=None)
    return np.asarray(X, dtype=np.float64)
