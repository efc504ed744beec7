"""Matching the empty-hand finger pattern to the current hand (Section 7, Fig. 8(c)-(d)).

The pattern is split once into three rigid parts: the two fingers (everything of the hand
below the palm's lower edge, on either side of the hand axis) and the rest (palm, wrist,
forearm). The current hand is the pattern turned about the tip by the change of the finger
direction and moved to the current tip (a roll about the optical axis is a rotation of the
image about the principal point, whatever the depth, so one rigid motion moves every part);
each finger is moved sideways besides, by half the change of the gap to start with and then
to where its outer half (the object can only cover its inner edge) matches the image best.
Pasting the moved parts, scaled by the light gain, over the current background gives the
image the camera would see without the held object: ``expected``.

Coordinates: image x right, y down, pixel centres at integers. The hand frame of a tip and
a finger direction: ``along`` the fingers from the palm towards their tips (0 at the tip, the
palm at negative ``along``), ``across`` the along direction turned +90 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from vservo.vs.arrays import BoolArray, FloatArray

__all__ = ["PART_FINGER_NEG", "PART_FINGER_POS", "PART_REST", "HandMatch", "hand_frame",
           "match_hand", "split_hand"]  # fmt: skip

PART_REST, PART_FINGER_NEG, PART_FINGER_POS = 1, 2, 3
"""Labels of :func:`split_hand` (0: not the hand); NEG/POS: the finger at negative/positive
``across``."""
F32 = npt.NDArray[np.float32]
_RIM_PX = 4
"""How far (px) around a finger's dark body the changes count as the finger's."""
_SEARCH_PX = 4
"""How far (px) either way of the gap's prediction a finger's sideways place is searched."""


@dataclass(frozen=True)
class HandMatch:
    """The pattern moved onto the current hand."""

    expected: F32
    """(H, W) grey levels the view would have without the held object."""
    hand: BoolArray
    """(H, W) where the moved pattern puts the hand."""
    fingers: BoolArray
    """(H, W) where it puts the two fingers."""
    shifts_px: tuple[float, float]
    """Sideways moves of the NEG and POS finger beyond the rigid motion, along ``across``."""
    finger_mismatch: float
    """Fraction of the fingers' outer halves (and their rim) the moved pattern misses by more
    than the noise threshold (0 = a perfect match)."""


def hand_frame(shape: tuple[int, int], tip_px: FloatArray,
               direction_rad: float) -> tuple[F32, F32]:  # fmt: skip
    """(H, W) ``along`` and ``across`` coordinates (px) of every pixel (module docstring)."""
    h, w = shape
    dx = np.arange(w, dtype=np.float32)[None, :] - np.float32(tip_px[0])
    dy = np.arange(h, dtype=np.float32)[:, None] - np.float32(tip_px[1])
    c, s = np.float32(math.cos(direction_rad)), np.float32(math.sin(direction_rad))
    return dx * c + dy * s, dy * c - dx * s


def split_hand(mask: BoolArray, view: F32, background: F32, tip_px: FloatArray,
               direction_rad: float, finger_width_px: float,
               ) -> tuple[npt.NDArray[np.int8], float]:  # fmt: skip
    """Labels (H, W) int8 of the hand ``mask`` (H, W) in the empty hand's ``view`` (H, W)
    against its ``background`` (H, W): :data:`PART_REST`, the two fingers; and the palm's
    lower edge on the hand axis as ``along`` (px, negative). No palm: ``ValueError``.

    Below the palm a finger is what is more than half as dark as the fingers (their 50 %
    grey level against the background: the black fingers, not their paler shadows) and what
    changed within ``_RIM_PX`` of that; the rest of what changed there is no part."""
    h, w = mask.shape
    u = np.array([math.cos(direction_rad), math.sin(direction_rad)])
    # walk up the hand axis from the tip until the palm closes the gap (two samples in a
    # row, so that a stray pixel in the gap does not end the fingers early)
    palm = math.nan
    for a in range(0, -int(40 * max(finger_width_px, 2.0)), -1):
        x, y = np.rint(tip_px + a * u).astype(int)
        x2, y2 = np.rint(tip_px + (a - 1) * u).astype(int)
        if not (0 <= x < w and 0 <= y < h and 0 <= x2 < w and 0 <= y2 < h):
            break
        if mask[y, x] and mask[y2, x2]:
            palm = a + 0.5
            break
    if math.isnan(palm):
        raise ValueError("no palm above the fingers on the hand axis")
    along, across = hand_frame(mask.shape, tip_px, direction_rad)
    parts = np.zeros(mask.shape, np.int8)
    parts[mask] = PART_REST
    below = mask & (along > palm)
    parts[below] = 0
    if below.sum() < 8:
        raise ValueError("nothing of the hand below the palm")
    dark = float(np.percentile(view[below], 5))
    finger = below & (view < (background + dark) / 2)
    # with what changed within a few pixels of it: its rim, the bright edge of its side
    # face, the near shadow -- they move with it
    grow = 2 * _RIM_PX + 1
    finger = cv2.dilate(finger.astype(np.uint8), np.ones((grow, grow), np.uint8)) > 0
    finger &= below
    parts[finger & (across < 0)] = PART_FINGER_NEG
    parts[finger & (across >= 0)] = PART_FINGER_POS
    return parts, palm


def _motion(tip_from: FloatArray, dir_from: float, tip_to: FloatArray, dir_to: float,
            across_px: float) -> FloatArray:  # fmt: skip
    """(2, 3) affine: turn about ``tip_from`` by the direction's change, move to ``tip_to``,
    then ``across_px`` along the new across direction."""
    d = dir_to - dir_from
    c, s = math.cos(d), math.sin(d)
    R = np.array([[c, -s], [s, c]])
    n = np.array([-math.sin(dir_to), math.cos(dir_to)])
    t = tip_to + across_px * n - R @ tip_from
    return np.hstack([R, t[:, None]])


def _warp(img: F32, A: FloatArray, box: tuple[int, int, int, int]) -> F32:
    """``img`` moved by ``A``, only inside ``box`` = (x0, y0, x1, y1) of the output."""
    x0, y0, x1, y1 = box
    B = A.copy()
    B[:, 2] -= (x0, y0)
    out = cv2.warpAffine(img, B, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)  # fmt: skip
    return np.asarray(out, np.float32)


def _box(mask: BoolArray, A: FloatArray, pad: int) -> tuple[int, int, int, int]:
    """Bounding box of ``mask`` moved by ``A``, padded and clipped to the image."""
    ys, xs = np.nonzero(mask)
    pts = np.column_stack([xs, ys]).astype(float) @ A[:, :2].T + A[:, 2]
    h, w = mask.shape
    x0, y0 = (max(int(v) - pad, 0) for v in pts.min(axis=0))
    x1, y1 = int(pts[:, 0].max()) + pad + 1, int(pts[:, 1].max()) + pad + 1
    return x0, y0, min(x1, w), min(y1, h)


def match_hand(
    view: F32,
    background: F32,
    pattern_view: F32,
    parts: npt.NDArray[np.int8],
    tip_pattern: tuple[FloatArray, float, float],
    tip_now: tuple[FloatArray, float, float],
    gain: float,
    threshold: float,
    palm_along: float,
) -> HandMatch:
    """Move the pattern (its view (H, W) and parts (H, W)) onto the current ``view``
    (H, W), every image float32 grey levels; ``tip_*`` = (tip_px (2,), direction_rad,
    gap_px); ``gain`` scales the pattern's grey levels to the current light."""
    (t0, d0, g0), (t1, d1, g1) = tip_pattern, tip_now
    # the pattern in the current light; the sensor saturates at 255
    scaled = np.minimum(pattern_view * np.float32(gain), np.float32(255.0))
    expected = background.copy()
    hand = np.zeros(view.shape, bool)
    fingers = np.zeros(view.shape, bool)
    A_rest = _motion(t0, d0, t1, d1, 0.0)
    rest = parts == PART_REST
    if rest.any():
        h, w = view.shape
        _paste(expected, hand, scaled, rest, A_rest, (0, 0, w, h))
    along0, across0 = hand_frame(parts.shape, t0, d0)
    shifts: list[float] = []
    mism: list[float] = []
    for label, side in ((PART_FINGER_NEG, -1.0), (PART_FINGER_POS, 1.0)):
        finger = parts == label
        if finger.sum() < 4:
            raise ValueError("the pattern has no finger on one side of the hand axis")
        # the finger's outer edge, +-3 px: what the held object cannot cover
        pv = pattern_view[finger]
        body = finger & (pattern_view < (np.percentile(pv, 5) + np.percentile(pv, 95)) / 2)
        centre = float(np.median(across0[body]))
        half = float(np.percentile(side * (across0[body] - centre), 98))
        out_px = side * (across0 - centre) - half  # > 0 outside the finger
        edge = np.abs(out_px) < 3.0
        beside = (along0 > palm_along + 3) & (along0 < -3)
        outer = edge & beside
        # judged: the finger's body 2.5-4.5 px inside its outer edge. Not the outside: the
        # pattern's finger part carries a few pixels of the set-up's background beyond the
        # edge (its rim mixes them in), which differ from today's where the hand stands
        # before another part of the scene (the bright arm column: by 30-50 grey levels,
        # measured), and pull the shift's fit by ~0.7 px, so the edge's own pixels are not
        # judged either. A finger 3 px or more from its place shows background here.
        judged = beside & (out_px > -4.5) & (out_px < -2.5)
        near = cv2.dilate(finger.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
        s0 = side * (g1 - g0) / 2.0
        box = _box(near, _motion(t0, d0, t1, d1, s0), _SEARCH_PX + 4)
        x0, y0, x1, y1 = box
        v_roi, b_roi = view[y0:y1, x0:x1], background[y0:y1, x0:x1]
        val = scaled * finger
        fm = finger.astype(np.float32)
        A0 = _motion(t0, d0, t1, d1, s0)
        region = _warp(outer.astype(np.float32), A0, box) > 0.5
        judge = _warp(judged.astype(np.float32), A0, box) > 0.5

        def cost(s: float, fm: F32 = fm, val: F32 = val, region: BoolArray = region,
                 v_roi: F32 = v_roi, b_roi: F32 = b_roi,
                 box: tuple[int, int, int, int] = box,
                 judge: BoolArray = judge) -> tuple[float, float]:  # fmt: skip
            A = _motion(t0, d0, t1, d1, s)
            m = _warp(fm, A, box)
            e = np.where(m > 0.5, _warp(val, A, box) / np.maximum(m, 1e-3), b_roi)
            r = np.abs(v_roi - e)
            return float(r[region].mean()), float((r[judge] > threshold).mean())

        steps = np.arange(-_SEARCH_PX, _SEARCH_PX + 1, dtype=float)
        costs = np.array([cost(s0 + k)[0] for k in steps])
        i = int(np.argmin(costs))
        best = s0 + steps[i]
        if 0 < i < len(steps) - 1:  # parabola through the minimum and its neighbours
            cm, cc, cp = costs[i - 1 : i + 2]
            den = cm - 2 * cc + cp
            if den > 0:
                best += float(np.clip(0.5 * (cm - cp) / den, -0.5, 0.5))
        else:  # at the end of the search: the finger is not near where the gap says
            best = math.nan
        # No minimum inside the search (the outer edge's surroundings differ from the
        # pattern's, e.g. beside the arm's foot column): the shift the jaws' opening gives,
        # judged there like any other.
        s_use = s0 if math.isnan(best) else best
        mism.append(cost(s_use)[1])
        shifts.append(best)
        A = _motion(t0, d0, t1, d1, s_use)
        _paste(expected, hand, scaled, finger, A, box, fingers)
    return HandMatch(expected, hand, fingers, (shifts[0], shifts[1]), max(mism))


def _paste(expected: F32, hand: BoolArray, values: F32, part: BoolArray, A: FloatArray,
           box: tuple[int, int, int, int], also: BoolArray | None = None) -> None:  # fmt: skip
    """Write ``values`` of ``part`` (H, W), moved by ``A``, into ``expected`` inside ``box``:
    the moved part's own grey levels where it covers at least half a pixel."""
    x0, y0, x1, y1 = box
    m = _warp(part.astype(np.float32), A, box)
    v = _warp(values * part, A, box) / np.maximum(m, 1e-3)
    inside = m > 0.5
    expected[y0:y1, x0:x1][inside] = v[inside]
    hand[y0:y1, x0:x1] |= inside
    if also is not None:
        also[y0:y1, x0:x1] |= inside
