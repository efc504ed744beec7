"""The gripper's calibration marker in the overhead colour image (issue 11).

From above, the forearm reaches the wrist over the palm and hides the hand; the gripper
carries a coloured ball on a rod (the cell's data sheet: :mod:`vservo.cell.handling`) that
the overhead camera sees beside the forearm. It is found by its **hue** in the (U, V)
plane, not by its grey level or its chroma's size: shading and the light level scale U and
V together (their angle stays), and the table, the arm and the fingers are grey (U = V = 0,
no angle at all).

1. RGB -> YUV (:func:`vservo.vision.overhead.to_yuv`).
2. A pixel is marker when its chroma exceeds ``min_chroma`` levels and its hue is within
   ``hue_tol_deg`` of the marker's hue.
3. Opening (isolated pixels), connected components; a candidate has an area in
   [``min_area_px``, ``max_area_px``] and is round: its area over that of its minimum
   enclosing circle at least ``min_roundness`` (a ball is a disc; a coloured object's edge
   of the same hue is not).
4. The roundest candidate of sufficient area wins; two nearly as round are refused
   (:class:`MarkerError`): the image is ambiguous, not guessed.

The centre is the region's centre of gravity (a sphere's image is an ellipse whose centre
is within a small fraction of a pixel of the sphere centre's image at this camera's angles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from vservo.vision.errors import VisionError
from vservo.vision.overhead import ChannelOrder, to_yuv
from vservo.vs.arrays import FloatArray

__all__ = ["MarkerError", "MarkerParams", "MarkerSighting", "find_marker", "hue_of_rgb"]


class MarkerError(VisionError):
    """The calibration marker is not in the overhead image (hidden by the arm, out of
    view), or two candidates are equally likely: turn the hand (the marker on the other
    side of the forearm) or move it nearer the image centre."""


def hue_of_rgb(rgb: tuple[float, float, float]) -> float:
    """The (U, V) angle in degrees of a colour given as RGB in 0..1 (ITU-R 601)."""
    r, g, b = rgb
    y = 0.299 * r + 0.587 * g + 0.114 * b
    return math.degrees(math.atan2(0.877 * (r - y), 0.492 * (b - y)))


@dataclass(frozen=True)
class MarkerParams:
    """How the marker is told from everything else (module docstring)."""

    hue_deg: float = hue_of_rgb((0.55, 0.03, 0.35))
    """The marker's hue: atan2(V, U), degrees (the cell's magenta ball: ~78 deg)."""
    hue_tol_deg: float = 12.0
    """The nearest other colour of the cell (purple, red) is >= 25 deg away."""
    min_chroma: float = 12.0
    """Levels of sqrt(U^2 + V^2): the ball in shadow at half light keeps > 30."""
    min_area_px: int = 60
    max_area_px: int = 20000
    min_roundness: float = 0.6
    ambiguity: float = 0.9
    """A runner-up at least this round relative to the best is refused as ambiguous."""


@dataclass(frozen=True)
class MarkerSighting:
    """The marker in one image."""

    centre_px: FloatArray
    """(2,) x right, y down, pixel centres at integers."""
    area_px: float
    roundness: float
    candidates: int
    """Round-enough regions of the marker's hue (1 when unambiguous)."""
    mask: npt.NDArray[np.bool_]
    """(H, W) the pixels of the marker's hue (before the choice): for the viewer."""


def find_marker(
    image: npt.ArrayLike, params: MarkerParams | None = None, channel_order: ChannelOrder = "rgb"
) -> MarkerSighting:
    """The calibration marker in an (H, W, 3) uint8 colour image; :class:`MarkerError` when
    it is not there or not unique."""
    p = params or MarkerParams()
    yuv = to_yuv(image, channel_order)
    u, v = yuv[..., 1], yuv[..., 2]
    chroma = np.hypot(u, v)
    hue = np.degrees(np.arctan2(v, u))
    dhue = np.abs((hue - p.hue_deg + 180.0) % 360.0 - 180.0)
    mask = (chroma >= p.min_chroma) & (dhue <= p.hue_tol_deg)
    m8 = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, cents = cv2.connectedComponentsWithStats(m8, connectivity=8)
    found: list[tuple[float, float, np.ndarray]] = []
    for k in range(1, n):
        area = float(stats[k, cv2.CC_STAT_AREA])
        if not p.min_area_px <= area <= p.max_area_px:
            continue
        ys, xs = np.nonzero(labels == k)
        pts = np.column_stack([xs, ys]).astype(np.float32)
        _, radius = cv2.minEnclosingCircle(pts)
        roundness = area / max(math.pi * (radius + 0.5) ** 2, 1.0)
        if roundness >= p.min_roundness:
            found.append((roundness, area, np.asarray(cents[k], float)))
    if not found:
        raise MarkerError(
            f"calibration marker not found: no round region of hue {p.hue_deg:.0f} +- "
            f"{p.hue_tol_deg:.0f} deg with {p.min_area_px}-{p.max_area_px} px "
            f"({int(mask.sum())} pixels of its hue in the image); turn the hand so that the "
            "marker is beside the forearm, or move it into the camera's view"
        )
    biggest = max(f[1] for f in found)
    found.sort(key=lambda f: -f[0] * f[1] / biggest)
    best = found[0]
    if len(found) > 1 and found[1][0] >= p.ambiguity * best[0] and found[1][1] >= 0.5 * best[1]:
        raise MarkerError(
            f"calibration marker ambiguous: {len(found)} round regions of its hue, the best "
            f"two at {np.round(best[2], 1).tolist()} and {np.round(found[1][2], 1).tolist()} "
            "px; remove the other object of that colour from the view"
        )
    return MarkerSighting(best[2], best[1], best[0], len(found), mask)
