"""What the services know of the handling side of the cell (Sections 6-7): the objects area on
the table that the overhead camera watches, and the gripper's calibration marker.

A cell's configuration, as :mod:`vservo.cell.workspace` is: numbers from the cell's
drawings and the gripper's data sheet, not read from the simulator; ``tests/`` checks that
the simulated scene is built to match.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vservo.cell.workspace import WorkingSpace

__all__ = ["FINGERS_DOWN_QUAT", "GRASP", "HANDLING_BOX", "MARKER", "OBJECTS_AREA", "GraspSpec",
           "Marker", "ObjectsArea", "matrix_quat", "quat_matrix", "yaw_quat"]  # fmt: skip


@dataclass(frozen=True)
class ObjectsArea:
    """A rectangle of the table (arm base frame, metres) under the overhead camera."""

    centre_base_m: tuple[float, float] = (0.50, 0.45)
    size_m: tuple[float, float] = (0.30, 0.40)
    table_z_base_m: float = 0.0

    def inside_m(self, p: np.ndarray) -> float:
        """How far (m) (x, y) of ``p`` lies inside the area's nearest edge (< 0: outside)."""
        c, h = np.asarray(self.centre_base_m), np.asarray(self.size_m) / 2
        return float(np.min(h - np.abs(np.asarray(p, float)[:2] - c)))

    def contains_xy(self, p: np.ndarray, margin_m: float = 0.0) -> bool:
        """Whether (x, y) of ``p`` lies inside, at least ``margin_m`` from the edges."""
        return self.inside_m(p) >= margin_m

    def volume(self, z_lo_m: float, z_hi_m: float, margin_m: float = 0.0) -> WorkingSpace:
        """The box over the area from ``z_lo_m`` to ``z_hi_m`` above the table, grown
        sideways by ``margin_m``."""
        c, s = self.centre_base_m, self.size_m
        z0 = self.table_z_base_m
        return WorkingSpace(
            (c[0], c[1], z0 + 0.5 * (z_lo_m + z_hi_m)),
            (s[0] + 2 * margin_m, s[1] + 2 * margin_m, z_hi_m - z_lo_m),
        )

    def grid_xy(self, nx: int, ny: int, shrink: float = 1.0) -> np.ndarray:
        """(nx * ny, 2) equidistant (x, y) over the area scaled by ``shrink`` about its centre."""
        c, h = np.asarray(self.centre_base_m), shrink * np.asarray(self.size_m) / 2
        xs = np.linspace(c[0] - h[0], c[0] + h[0], nx) if nx > 1 else np.array([c[0]])
        ys = np.linspace(c[1] - h[1], c[1] + h[1], ny) if ny > 1 else np.array([c[1]])
        return np.array([[x, y] for x in xs for y in ys])


@dataclass(frozen=True)
class Marker:
    """The gripper's calibration marker: a coloured ball on a rod from the palm."""

    in_tip_frame_m: tuple[float, float, float] = (0.15, 0.0, -0.085)
    """Its centre in the hand-tip (tool) frame: 150 mm along tool x (away from the stereo
    cameras with the fingers down), 85 mm above the tip (the palm's mid-height)."""
    radius_m: float = 0.012
    rgb: tuple[float, float, float] = (0.55, 0.03, 0.35)
    """Its colour (a dark magenta: unsaturated up to 150 % light), for
    :class:`vservo.vision.markers.MarkerParams`."""

    def centre_base_m(self, p_tip_base_m: np.ndarray, quat_tip_base: np.ndarray) -> np.ndarray:
        """(3,) its centre in the base frame from the hand tip's pose (quaternion w, x, y, z)."""
        return np.asarray(p_tip_base_m, float) + quat_matrix(quat_tip_base) @ np.asarray(
            self.in_tip_frame_m
        )

    def tip_for(self, marker_xy_m: np.ndarray, side: int, z_tip_m: float) -> np.ndarray:
        """(3,) the hand tip that puts the marker's centre above ``marker_xy_m`` (2,) with
        the marker across the forearm on ``side`` (fixed point of :meth:`yaw_beside_forearm`:
        the marker's direction depends on where the tip is)."""
        reach = math.hypot(self.in_tip_frame_m[0], self.in_tip_frame_m[1])
        tip = np.asarray(marker_xy_m, float).copy()
        for _ in range(20):
            a = self.yaw_beside_forearm(tip, side)
            tip = np.asarray(marker_xy_m, float) - reach * np.array([math.cos(a), math.sin(a)])
        return np.array([tip[0], tip[1], z_tip_m])

    def yaw_beside_forearm(self, p_tip_base_m: np.ndarray, side: int) -> float:
        """The direction (rad from the base's x, about its z) in which the marker should
        stand from the hand axis: across the forearm's line, on ``side`` (+1 left, -1
        right, seen from the base); from above the forearm runs from the base towards the
        wrist."""
        radial = math.atan2(float(p_tip_base_m[1]), float(p_tip_base_m[0]))
        return radial + side * math.pi / 2


@dataclass(frozen=True)
class GraspSpec:
    """The gripper's data sheet and the cell's grasp rules (Section 6): objects are taken
    from the side, the fingers horizontal at an a-priori height, the jaws closing across
    the object's longest edge.

    With the fingers horizontal the hand's lowest part is the wrist (40 mm radius about
    the tool axis): at 45 mm the wrist clears the table by 5 mm and the 10 mm high fingers
    take an object between 40 and 50 mm above the table, so every object taller than
    50 mm and no longer along its longest edge than the fingers can be held."""

    height_m: float = 0.045
    """The hand tip's height above the table at the grasp (the a-priori Z)."""
    finger_length_m: float = 0.065
    finger_width_m: float = 0.010
    """Across the jaws (tool y)."""
    max_opening_m: float = 0.080
    clearance_m: float = 0.010
    """Opening beyond the object's width on each side while the jaws come down."""
    hand_reach_m: float = 0.23
    """From the hand tip back along the fingers: what the palm and wrist cover from above
    below the objects' tops (further back the forearm rises)."""
    palm_depth_m: float = 0.04
    """Along the fingers, behind them."""
    palm_width_m: float = 0.12
    """Across the jaws."""
    wrist_width_m: float = 0.08
    """Across the jaws, behind the palm (the wrist's housing)."""
    tip_beyond_m: float = 0.005
    """The finger tips stand this far past the object's far side (where the fingers reach)."""
    palm_gap_m: float = 0.010
    """The palm stays at least this far from the object's near side."""
    min_overlap_m: float = 0.02
    """The fingers must cover at least this much of the object along their length."""
    approach_m: float = 0.10
    """The jaws come down vertically from this far above the grasp and leave the same way."""
    lift_m: float = 0.15
    """Lifted this far to check the grasp (the overhead camera then sees a 60 mm object's
    region about 1.4 times as large; at 100 mm the fingers' occlusion left 1.1)."""
    min_held_m: float = 0.005
    """A closed gripper narrower than this holds nothing."""


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of the unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q, float) / float(np.linalg.norm(q))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def yaw_quat(q: np.ndarray, yaw_rad: float) -> np.ndarray:
    """(4,) the orientation ``q`` (w, x, y, z) turned by ``yaw_rad`` about the base's z."""
    h = 0.5 * yaw_rad
    a = np.array([math.cos(h), 0.0, 0.0, math.sin(h)])
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = np.asarray(q, float)
    out = np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])  # fmt: skip
    return out / float(np.linalg.norm(out))


def matrix_quat(R: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z), w >= 0, of the rotation matrix ``R`` (3, 3)."""
    R = np.asarray(R, float)
    t = float(np.trace(R))
    if t > 0.0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-300))
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    out = np.array(q) / float(np.linalg.norm(q))
    return -out if out[0] < 0 else out


@dataclass(frozen=True)
class InspectionSpec:
    """The viewing set-up of the shape inspection (Section 7) and its servo loops.

    The camera zooms in for the inspection: at the calibration's 17 mm the cell's pegs
    (25-45 mm across) image at 25-40 px from the field of sharp view, too few for a shape
    descriptor (:mod:`vservo.vision.ar_shape` needs ~44 px); at 30 mm they image at
    45-75 px. The calibrated optical axis is kept (a zoom lens turning about its principal
    point; a real lens's axis wanders a little, which the face-on-axis servo does not need
    to know), and the focus follows the face's depth along it."""

    camera: int = 0
    zoom_m: float = 0.030
    """The inspection's focal length (the head's longest)."""
    near_margin_m: float = 0.02
    """The standard view's face stands this far inside the near end of the reachable
    stretch of the field of sharp view."""
    box_margin_m: float = 0.01
    """The hand tip stays this far inside the arm driver's box along the axis."""
    servo_factor_m_per_px: float = 0.10
    """s of the approach (Jacobian 1): the step along the axis per px of finger-width error.
    The true gain is s times |dQ/dZ|, measured ~6.7 px/m over the stretch (1.25-1.5 m at
    30 mm; Q / Z would say 12, the servo's record says less): ~0.67 per cycle."""
    width_tolerance_px: float = 0.1
    """The approach stops when the finger width is this near Q* (~8 mm of depth)."""
    max_step_m: float = 0.15
    rotate_factor: float = 1.0
    """s of the standardising turn (Jacobian 1: radians of turn per radian of tilt)."""
    tilt_tolerance_rad: float = 0.003
    max_cycles: int = 25
    out_of_view_y_m: float = 0.25
    """For the background the hand moves sideways to this base y (same x, z, same turn):
    the whole arm leaves the zoomed view there; the arm's foot column stays in both."""


INSPECTION = InspectionSpec()

OBJECTS_AREA = ObjectsArea()
GRASP = GraspSpec()
FINGERS_DOWN_QUAT = (0.0, 0.0, 1.0, 0.0)
"""The hand with the fingers pointing straight down, as the arm starts (tool z = -Z,
tool x = -X: a half turn about the base's y)."""
MARKER = Marker()
HANDLING_BOX = OBJECTS_AREA.volume(0.02, 0.40, margin_m=0.03)
"""Where the arm driver also accepts targets (beside the working space's box): over the
objects area, the hand tip from 20 mm to 400 mm above the table."""
