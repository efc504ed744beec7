"""Where the held object is shown to a camera (Section 7): poses along the estimated optical
axis, the turn about it, and the image scale at the object's face.

The object was taken from the side with tool x up (:mod:`vservo.handling.grasp_plan`), so
its vertical axis is the tool's x axis and its bottom face lies ``GRASP.height_m`` along
-x from the hand tip. Turning tool x onto the camera's optical axis, pointing away from the
camera, shows the camera that bottom face (the one that goes into the hole) with the
fingers orthogonal to the axis; the fingers' own direction (tool z) is chosen to point down
in the image, so that the standardising turn of Section 7 is a small correction.

The paper puts the hand tip on the axis; here the object's face centre is put there (the
grasp plan knows where the object lies between the fingers), so the camera looks straight
along the object and sees its face, not a side wall, and a turn about the axis leaves the
face where it is.

Frames and units: base frame, metres; ``offset_m`` is the signed distance along the axis
from the calibration's reference point (positive: away from the camera), as the field of
sharp view's ``near_offset_m``/``far_offset_m`` are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vservo.calib.model import CameraCalibration
from vservo.cell import WorkingSpace
from vservo.errors import CalibrationError, InspectionError
from vservo.vs import decompose
from vservo.vs.arrays import FloatArray, frozen

__all__ = ["ViewAxis", "face_in_tool", "face_scale_m_per_px", "fingers_m_per_px",
           "rotate_about", "rotation", "view_pose"]  # fmt: skip

_DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class ViewAxis:
    """One camera's estimated optical axis, field of sharp view and centre (calibration)."""

    reference_base_m: FloatArray
    """(3,) the sharp-view scan's reference point on the axis."""
    direction_base: FloatArray
    """(3,) unit, away from the camera."""
    near_offset_m: float
    far_offset_m: float
    centre_base_m: FloatArray
    """(3,) the camera centre, the null space of M (no intrinsics needed)."""

    @staticmethod
    def of(cam: CameraCalibration) -> ViewAxis:
        """From a camera's calibration, which must have its field of sharp view."""
        sv = cam.sharp_view
        if sv is None:
            raise CalibrationError(
                f"the calibration of camera {cam.name!r} has no field of sharp view: run "
                "`vservo run calibrate` with the axes and the sharp-view scan (the default)"
            )
        d = np.asarray(sv.direction_base, float)
        return ViewAxis(
            reference_base_m=frozen(np.asarray(sv.reference_base_m, float)),
            direction_base=frozen(d / np.linalg.norm(d)),
            near_offset_m=float(sv.near_offset_m),
            far_offset_m=float(sv.far_offset_m),
            centre_base_m=frozen(decompose(np.asarray(cam.M, float)).C),
        )

    def at(self, offset_m: float) -> FloatArray:
        """(3,) the axis point ``offset_m`` from the reference."""
        return np.asarray(self.reference_base_m + offset_m * self.direction_base)

    def offset_of(self, p_base_m: np.ndarray) -> float:
        """Signed offset of ``p_base_m``'s foot on the axis from the reference."""
        return float((np.asarray(p_base_m) - self.reference_base_m) @ self.direction_base)

    def distance(self, p_base_m: np.ndarray) -> float:
        """Depth of ``p_base_m`` (3,) along the axis from the camera centre (m): the focus
        distance that makes it sharp."""
        return float((np.asarray(p_base_m) - self.centre_base_m) @ self.direction_base)

    def tip_range(self, face_tool_m: np.ndarray, R: np.ndarray, box: WorkingSpace
                  ) -> tuple[float, float]:  # fmt: skip
        """(lo, hi) face offsets for which the hand tip, the face on the axis with the hand
        turned to ``R``, stays inside ``box``; InspectionError when none does."""
        # tip(t) = reference + t d - R face: linear in t, so a slab test per coordinate.
        base = self.reference_base_m - R @ face_tool_m
        lo, hi = -math.inf, math.inf
        for k in range(3):
            dk = float(self.direction_base[k])
            a, b = (box.lo[k] - base[k]), (box.hi[k] - base[k])
            if abs(dk) < 1e-12:
                if not a <= 0.0 <= b:
                    lo, hi = math.inf, -math.inf
                continue
            t0, t1 = sorted((a / dk, b / dk))
            lo, hi = max(lo, t0), min(hi, t1)
        if lo > hi:
            raise InspectionError(
                "the arm cannot put the object on the camera's optical axis inside its box "
                f"{box.lo.round(3).tolist()}..{box.hi.round(3).tolist()}: recalibrate"
            )
        return lo, hi


def face_in_tool(tip_base_m: np.ndarray, R_tool_base: np.ndarray, centre_base_m: np.ndarray,
                 height_m: float) -> FloatArray:  # fmt: skip
    """(3,) the held object's bottom-face centre in the tool frame, from the grasp: the
    region's centre ``centre_base_m`` on the grasp plane and the grasp height ``height_m``
    (the face is the table plane, ``height_m`` below the tip along -tool x)."""
    c = R_tool_base.T @ (np.asarray(centre_base_m, float) - np.asarray(tip_base_m, float))
    return np.array([-height_m, c[1], c[2]])


def view_pose(axis: ViewAxis, face_tool_m: np.ndarray, offset_m: float, roll_rad: float = 0.0
              ) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """(tip (3,), R (3, 3)) of the hand showing the held object's face on the axis at
    ``offset_m``: tool x along the axis (away from the camera), the fingers (tool z) as
    near the base's down as orthogonality allows, turned by ``roll_rad`` about the axis."""
    x = axis.direction_base
    z = _DOWN - float(_DOWN @ x) * x
    if np.linalg.norm(z) < 1e-6:
        raise InspectionError("the optical axis is vertical: the fingers have no down")
    z = z / np.linalg.norm(z)
    R = np.column_stack([x, np.cross(z, x), z])
    R = rotation(x, roll_rad) @ R
    tip = axis.at(offset_m) - R @ np.asarray(face_tool_m, float)
    return tip, R


def rotation(axis: np.ndarray, angle_rad: float) -> FloatArray:
    """(3, 3) rotation by ``angle_rad`` about the unit vector ``axis`` (right hand)."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    Kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * Kx + (1.0 - math.cos(angle_rad)) * (Kx @ Kx)


def rotate_about(tip: np.ndarray, R: np.ndarray, point: np.ndarray, axis: np.ndarray,
                 angle_rad: float) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """The hand pose (tip (3,), R (3, 3)) turned by ``angle_rad`` about the line through
    ``point`` along ``axis``: every point of the hand (and the held object) turns with it."""
    Q = rotation(axis, angle_rad)
    p = np.asarray(point, float)
    return p + Q @ (np.asarray(tip, float) - p), Q @ np.asarray(R, float)


def fingers_m_per_px(gap_px: float, finger_width_px: float, opening_m: float,
                     finger_width_m: float) -> float:
    """Image scale at the fingers' depth (m per px) from their OUTER edges: the hand's outer
    width in the image (the gap plus two fingers) over its known outer width (the jaws'
    opening plus two finger widths). A held object's face, nearer the camera, hides the
    fingers' inner edges (the detector's own finger width then reads up to 9 % low,
    measured), never the outer ones, and moves the gap and the widths by the same amount."""
    outer_px = gap_px + 2.0 * finger_width_px
    if not outer_px > 0.0:
        raise InspectionError("the fingers' outer width in the image is not positive")
    return (opening_m + 2.0 * finger_width_m) / outer_px


def face_scale_m_per_px(axis: ViewAxis, tip_base_m: np.ndarray, face_base_m: np.ndarray,
                        finger_width_px: float, finger_width_m: float) -> float:  # fmt: skip
    """Image scale at the object's face (m per px) from the fingers' apparent width: the
    fingers are at the tip's depth, the face nearer; a pinhole's scale is proportional to
    depth."""
    if not finger_width_px > 0.0:
        raise InspectionError("the fingers' width in the image is not positive")
    return (finger_width_m / finger_width_px) * axis.distance(face_base_m) / axis.distance(
        tip_base_m
    )
