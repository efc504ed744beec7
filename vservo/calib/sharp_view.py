"""The field of sharp view (Section 5) from sharpness measured along an optical axis.

The calibration moves the hand tip along each camera's estimated optical axis and, at each
stop, the features service measures the *edge sharpness* of the finger boundaries at the
hand tip in that camera's image: on every row of the lower part of both fingers, the
grey-level profile across each of the four side boundaries, its steepest one-pixel step
divided by the boundary's contrast (bright minus dark level, each the median of one end of
the profile); the sharpness is the median of these ratios. It is 1 for an ideal step edge
and falls as the edge blurs (about 1 / (2.5 sigma) for a Gaussian blur of sigma px), and
it does not depend on the background's brightness or texture. A stop where the hand tip
is not found gives no measurement.

This module is the part that needs no cell: the places of the scan, the near and far
limits from the sharpness profile (where it falls below ``threshold`` times its peak,
walking outwards from the peak, linearly interpolated between stops), and the sharp-view
rectangles: the image corners back-projected through M onto the planes normal to the
axis at those limits. Offsets are signed distances along the axis direction from the
scan's reference point, metres; negative is towards P1 (the camera side when X1 > X2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vservo.calib.model import SharpView
from vservo.cell import WorkingSpace
from vservo.errors import CalibrationError
from vservo.vs import back_project_ray

__all__ = [
    "MIN_MEASUREMENTS",
    "SharpLimits",
    "field_of_sharp_view",
    "image_corners_px",
    "scan_places",
    "sharp_limits",
    "sharp_view_rectangle",
]

MIN_MEASUREMENTS = 5
"""Fewer sharpness measurements along an axis than this cannot bound a peak."""


@dataclass(frozen=True)
class SharpLimits:
    """Near and far limits of sharp view along the axis, offsets in metres."""

    near_offset_m: float
    far_offset_m: float
    near_bounded: bool
    """False when sharpness never fell below the limit on the near side: the near limit is
    then at least ``near_offset_m`` (the first offset measured)."""
    far_bounded: bool
    peak_offset_m: float
    peak_sharpness: float


def scan_places(
    point_base_m: npt.ArrayLike,
    direction_base: npt.ArrayLike,
    half_range_m: float,
    steps: int,
    box: WorkingSpace,
) -> list[tuple[float, np.ndarray]]:
    """``steps`` equidistant offsets in [-half_range_m, +half_range_m] along the axis
    through ``point_base_m`` (3,) with unit ``direction_base`` (3,); the (offset, place (3,))
    pairs whose place is inside ``box`` (the arm's reach), in increasing offset."""
    p0 = np.asarray(point_base_m, dtype=float)
    d = np.asarray(direction_base, dtype=float)
    out = []
    for t in np.linspace(-half_range_m, half_range_m, steps):
        p = p0 + t * d
        if box.contains(p):
            out.append((float(t), p))
    return out


def sharp_limits(
    offsets_m: Sequence[float] | np.ndarray,
    sharpness: Sequence[float] | np.ndarray,
    threshold: float,
) -> SharpLimits:
    """Where sharpness (N,) at increasing ``offsets_m`` (N,) falls below ``threshold`` x peak.

    Walks outwards from the peak on each side to the first measurement below the limit and
    interpolates linearly between it and its neighbour towards the peak. A side that never
    falls below the limit is unbounded: its limit is the outermost offset measured.
    """
    offs = np.asarray(offsets_m, dtype=float)
    vals = np.asarray(sharpness, dtype=float)
    if offs.ndim != 1 or offs.shape != vals.shape:
        raise CalibrationError(
            f"sharpness profile: {offs.shape} offsets for {vals.shape} measurements"
        )
    if offs.size < 2 or not (np.all(np.isfinite(offs)) and np.all(np.isfinite(vals))):
        raise CalibrationError("sharpness profile: need at least 2 finite measurements")
    if np.any(np.diff(offs) <= 0.0):
        raise CalibrationError("sharpness profile: offsets must be strictly increasing")
    if not 0.0 < threshold < 1.0:
        raise CalibrationError(f"sharpness threshold must be in (0, 1), got {threshold}")
    peak = int(np.argmax(vals))
    limit = threshold * vals[peak]
    near, near_b = float(offs[0]), False
    for i in range(peak, 0, -1):
        if vals[i - 1] < limit:
            near = float(
                offs[i - 1]
                + (limit - vals[i - 1]) / (vals[i] - vals[i - 1]) * (offs[i] - offs[i - 1])
            )
            near_b = True
            break
    far, far_b = float(offs[-1]), False
    for i in range(peak, len(vals) - 1):
        if vals[i + 1] < limit:
            far = float(
                offs[i] + (vals[i] - limit) / (vals[i] - vals[i + 1]) * (offs[i + 1] - offs[i])
            )
            far_b = True
            break
    return SharpLimits(near, far, near_b, far_b, float(offs[peak]), float(vals[peak]))


def image_corners_px(image_size: tuple[int, int]) -> np.ndarray:
    """(4, 2) the centres of the image's corner pixels, clockwise from the top left."""
    w, h = image_size
    return np.array([(0.0, 0.0), (w - 1.0, 0.0), (w - 1.0, h - 1.0), (0.0, h - 1.0)])


def sharp_view_rectangle(
    M: npt.ArrayLike,
    centre_base_m: npt.ArrayLike,
    direction_base: npt.ArrayLike,
    image_size: tuple[int, int],
) -> np.ndarray:
    """(4, 3) the image corners back-projected through M (3, 4) onto the plane through
    ``centre_base_m`` (3,) normal to ``direction_base`` (3,), base frame, metres."""
    c0 = np.asarray(centre_base_m, dtype=float)
    d = np.asarray(direction_base, dtype=float)
    out = []
    for px in image_corners_px(image_size):
        ray = back_project_ray(M, px)
        denom = float(np.dot(ray.direction, d))
        if abs(denom) < 1e-9:
            raise CalibrationError(
                "sharp-view rectangle: a corner's viewing ray is parallel to the plane"
                " normal to the axis (is the axis estimate wrong?)"
            )
        lam = float(np.dot(c0 - ray.point, d)) / denom
        out.append(ray.point + lam * ray.direction)
    return np.array(out)


def field_of_sharp_view(
    M: npt.ArrayLike,
    point_base_m: npt.ArrayLike,
    direction_base: npt.ArrayLike,
    image_size: tuple[int, int],
    offsets_m: Sequence[float],
    sharpness: Sequence[float],
    threshold: float,
    camera: int,
) -> SharpView:
    """The field of sharp view of camera ``camera`` from its profile along the axis.

    ``offsets_m`` (N,) and ``sharpness`` (N,) are the scan's measurements (N >= 5), along
    the axis through ``point_base_m`` (3,) with unit ``direction_base`` (3,).
    """
    if len(sharpness) < MIN_MEASUREMENTS:
        raise CalibrationError(
            f"field of sharp view of camera {camera}: only {len(sharpness)}"
            " sharpness measurements along the axis (hand tip lost?)"
        )
    lim = sharp_limits(offsets_m, sharpness, threshold)
    p0 = np.asarray(point_base_m, dtype=float)
    d = np.asarray(direction_base, dtype=float)

    def rect(t: float) -> list[list[float]]:
        return sharp_view_rectangle(M, p0 + t * d, d, image_size).tolist()  # type: ignore[no-any-return]

    return SharpView(
        reference_base_m=p0.tolist(),
        direction_base=d.tolist(),
        near_offset_m=lim.near_offset_m,
        far_offset_m=lim.far_offset_m,
        near_corners_base_m=rect(lim.near_offset_m),
        far_corners_base_m=rect(lim.far_offset_m),
        sharpness_threshold=float(threshold),
        profile_offset_m=[float(v) for v in offsets_m],
        profile_sharpness=[float(v) for v in sharpness],
        near_bounded=lim.near_bounded,
        far_bounded=lim.far_bounded,
    )
