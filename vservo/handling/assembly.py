"""Assembly servoing of a cylinder (Section 8): the goal in both images, the stacked
Jacobian and one control step. Pure maths over the measurements and the assembly view's
projection matrices M1, M2 (the controller's job drives the arm with it).

* *State and control.* S_v is the hand tip P (3,), C a displacement of it (the grasp
  keeps the peg's pose in the hand: it moves with the tip).
* *Measurement.* Q(t) = (p1, p2), the peg bottom face's tangent points in the left and
  right images; Q* = (p1*, p2*), where they must be (eq. 13).
* *Jacobian.* Eq. (11) at the peg's tangent point X (not the hand tip: the image moves
  with the point that is measured; the tip is ~50 mm above and beside it), its
  pseudo-inverse eq. (12), the control C = s J^+ (Q* - Q) of eq. (10).
* *Goal.* The paper puts Q* on the hole's tangent points, i.e. the peg's bottom face in
  the board's plane. Here the servo ends ``hover_m`` above it (the insertion is a guarded
  move of its own), and a peg narrower than the hole by the clearance: its tangent point
  lies ``R - r`` nearer the hole's centre than the hole's. So X* = X_hole + h z - (R - r) n
  (n: the board's horizontal normal to its long edges, towards the cameras), X_hole the
  hole's tangent points triangulated (they correspond: Fig. 10(b)), and Q* = (M1 X*,
  M2 X*). Only this offset of ~20 mm goes through the calibration: an error of M of 1 %
  moves the goal by ~0.2 mm, where a goal found by look-and-move would move by 1 % of
  the distance from the last calibration sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vservo.errors import ServoError
from vservo.vs import project, stacked_jacobian
from vservo.vs.arrays import FloatArray, frozen
from vservo.vs.law import control_law
from vservo.vs.linalg import pinv
from vservo.vs.lines import triangulate

__all__ = ["AssemblyGoal", "assembly_goal", "board_normal", "bottom_circle", "control_step"]


@dataclass(frozen=True)
class AssemblyGoal:
    """Where the peg's tangent points must be, and the scene points behind them."""

    q_star_px: FloatArray
    """(4,) (x1, y1, x2, y2)."""
    hole_tangent_base_m: FloatArray
    """(3,) the hole's tangent point, triangulated."""
    goal_base_m: FloatArray
    """(3,) X*, the peg's tangent point at the goal."""
    normal_base: FloatArray
    """(3,) n, horizontal, normal to the board's long edges, towards the cameras."""


def board_normal(Ms: Sequence[npt.ArrayLike], near_left_px: Sequence[npt.ArrayLike],
                 near_right_px: Sequence[npt.ArrayLike]) -> FloatArray:  # fmt: skip
    """(3,) n from the plate's near corners in both images (each corner corresponds
    between the images: it is one scene point), triangulated: the horizontal normal to the
    near edge on the cameras' side. The edge e runs left to right in the images, i.e. along
    the cameras' right = forward x up, so e x up points back at them."""
    a = triangulate(Ms, list(near_left_px))
    b = triangulate(Ms, list(near_right_px))
    e = b - a
    e[2] = 0.0
    n_e = float(np.linalg.norm(e))
    if n_e < 1e-3:
        raise ServoError("the plate's near corners triangulate to one point: no board edge")
    e /= n_e
    n = np.cross(e, [0.0, 0.0, 1.0])
    return frozen(n)


def assembly_goal(Ms: Sequence[npt.ArrayLike], hole_tangent_px: Sequence[npt.ArrayLike],
                  normal_base: npt.ArrayLike, hole_radius_m: float, peg_radius_m: float,
                  hover_m: float, tangent: bool = True) -> AssemblyGoal:  # fmt: skip
    """Q* for the peg's tangent points ``hover_m`` above the hole, centred on it (module
    docstring); ``hole_tangent_px``: the hole's tangent point in each image. ``tangent``
    False: the points are the ellipses' centres (no clearance offset)."""
    if not (math.isfinite(hover_m) and hover_m >= 0.0):
        raise ServoError(f"hover height {hover_m!r} m: give a height >= 0")
    if peg_radius_m > hole_radius_m:
        raise ServoError(f"the peg (radius {peg_radius_m * 1e3:.1f} mm) does not fit the hole "
                         f"(radius {hole_radius_m * 1e3:.1f} mm): choose another hole")  # fmt: skip
    n = np.asarray(normal_base, float)
    x_h = triangulate(Ms, [np.asarray(p, float) for p in hole_tangent_px])
    rim = (hole_radius_m - peg_radius_m) if tangent else 0.0
    x_g = x_h + np.array([0.0, 0.0, hover_m]) - rim * n
    q = np.concatenate([project(M, x_g) for M in Ms])
    return AssemblyGoal(frozen(q), frozen(x_h), frozen(x_g), frozen(n))


def bottom_circle(tip_base_m: npt.ArrayLike, centre_from_tip_base_m: npt.ArrayLike,
                  radius_m: float, n: int = 48) -> FloatArray:  # fmt: skip
    """(n, 3) the held peg's bottom face circle: its centre at the tip plus the grasp's
    offset (base frame; the grasp keeps it while the hand only translates)."""
    c = np.asarray(tip_base_m, float) + np.asarray(centre_from_tip_base_m, float)
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return c + radius_m * np.column_stack([np.cos(t), np.sin(t), np.zeros_like(t)])


def control_step(Ms: Sequence[npt.ArrayLike], peg_tangent_base_m: npt.ArrayLike,
                 q_px: npt.ArrayLike, q_star_px: npt.ArrayLike, s: float,
                 max_step_m: float) -> FloatArray:  # fmt: skip
    """(3,) C = s J^+(X) (Q* - Q) (eqs. 10-12) at the peg's tangent point X, clipped to
    ``max_step_m`` (a far first measurement does not throw the arm across the board)."""
    J = stacked_jacobian(Ms, peg_tangent_base_m)
    c = control_law(pinv(J), q_px, q_star_px, s, 0.0)
    norm = float(np.linalg.norm(c))
    if norm > max_step_m:
        c = c * (max_step_m / norm)
    return frozen(c)
