"""Finger candidates: dark, elongated regions, found with thresholds taken from the image.

Darkness is measured relative to the local background: a grey-level closing with a kernel
wider than a finger (``background``) removes the fingers, and a pixel's relative darkness
is ``1 - grey / background``. That is independent of the light level (a gain of 0.5 or 1.5
leaves it unchanged) and of a table's texture (multiplied into the background, it divides
out). Each candidate region is then cut at a fraction of its OWN darkest decile (a local,
per-region threshold), which separates the black fingers from the mid-grey palm they are
attached to whatever the absolute levels are. Everything runs on an image reduced by
``scale`` (2: a 640 x 480 image is searched at 320 x 240); coordinates are returned at full
resolution, (0, 0) the centre of the top-left pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from services.features.handtip.params import HandTipParams

BORDER_PX = 2
"""A region this close to the image border (full resolution) touches it."""
SIDES = ("left", "right", "top", "bottom")
"""The image borders by name, as reasons give them."""


@dataclass(frozen=True)
class Blob:
    """One dark elongated region; ``direction`` is a unit (x, y) vector, sign arbitrary."""

    centre: np.ndarray
    """(2,) centroid, full-resolution px."""
    direction: np.ndarray
    """(2,) unit vector along the long axis."""
    length_px: float
    width_px: float
    s_lo: float
    """Extent along ``direction`` relative to ``centre`` (px): lowest ..."""
    s_hi: float
    """... and highest."""
    border_lo: bool
    """The end at ``s_lo`` touches the image border."""
    border_hi: bool
    border_side: bool
    """The region touches the border elsewhere (a finger cut lengthwise)."""
    darkness: float
    """Relative darkness of the region's darkest decile (0 .. 1)."""
    sides: tuple[str, ...] = ()
    """The image borders (:data:`SIDES`) the region touches."""


def border_sides(pts: np.ndarray, shape: tuple[int, ...], margin: float) -> tuple[str, ...]:
    """The borders (:data:`SIDES`) that image points (N, 2) come within ``margin`` px of or
    lie beyond, in the order of :data:`SIDES`; ``shape`` is the image's (H, W)."""
    h, w = shape[:2]
    x, y = pts[:, 0], pts[:, 1]
    near = (x < margin, x > w - 1 - margin, y < margin, y > h - 1 - margin)
    return tuple(s for s, n in zip(SIDES, near, strict=True) if bool(np.any(n)))


def named(sides: tuple[str, ...]) -> str:
    """`` (left)``, `` (left, top)``: the borders a reason names; empty if none."""
    return f" ({', '.join(sides)})" if sides else ""


def _reduce(img: np.ndarray, scale: int) -> np.ndarray:
    if scale == 1:
        return img
    h, w = img.shape
    return cv2.resize(img, (w // scale, h // scale), interpolation=cv2.INTER_AREA)


def relative_darkness(small: np.ndarray, kernel_px: int) -> tuple[np.ndarray, np.ndarray]:
    """(relative darkness, background - grey) of a (H, W) uint8 image, both float32 (H, W)."""
    k = cv2.getStructuringElement(cv2.MORPH_RECT, (kernel_px, kernel_px))
    bg = cv2.morphologyEx(small, cv2.MORPH_CLOSE, k).astype(np.float32)
    diff = bg - small.astype(np.float32)
    return diff / np.maximum(bg, 1.0), diff


def find_blobs(
    img: np.ndarray, p: HandTipParams, scale: int, width_px: float,
    stubs: list[Blob] | None = None,
) -> list[Blob]:  # fmt: skip
    """Finger candidates in the (H, W) uint8 ``img`` searched at 1/``scale`` resolution for
    fingers about ``width_px`` wide (full resolution). ``stubs``, if given, receives the
    regions of a finger's width that touch the border but are too short to be candidates
    (the little of a finger the image still shows: a reason names that border)."""
    small = _reduce(img, scale)
    kernel = int(max(7, 2 * round(1.6 * width_px / scale) + 1))
    rd, diff = relative_darkness(small, kernel)
    low = ((rd > p.min_darkness) & (diff > p.min_contrast)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(low, connectivity=8)
    min_area = max(4, p.min_area_px // (scale * scale))
    max_area = 40 * p.max_width_px**2 / (scale * scale)
    # Each region's own darkness (its darkest 3 x 3 mean: one dark pixel is noise) sets the
    # threshold of its core.
    peak = cv2.blur(rd, (3, 3))
    cut = np.full(n, np.inf, np.float32)
    for i in np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= min_area):
        if i == 0:
            continue
        x, y, w, h = (int(v) for v in stats[i, :4])
        inside = labels[y : y + h, x : x + w] == i
        cut[i] = p.core_fraction * float(peak[y : y + h, x : x + w][inside].max())
    core = (rd > cut[labels]).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(core, connectivity=8)
    out: list[Blob] = []
    for i in np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= min_area):
        x, y, w, h, area = (int(v) for v in stats[i])
        if i == 0 or area > max_area:
            continue
        mask = (labels[y : y + h, x : x + w] == i).astype(np.uint8)
        blob = _shape(mask, (x, y), p, scale, small.shape, rd)
        if blob is None:
            continue
        elongation = blob.length_px / blob.width_px
        if elongation >= p.min_elongation:
            out.append(blob)
        elif (
            (blob.border_lo or blob.border_hi)
            and elongation >= p.min_cut_elongation
            and blob.darkness >= p.black_darkness
        ):
            out.append(blob)  # what the border leaves of a finger entering the image
        elif stubs is not None and blob.sides:
            stubs.append(blob)
    return out


def _shape(
    mask: np.ndarray, at: tuple[int, int], p: HandTipParams, scale: int,
    size: tuple[int, int], rd: np.ndarray,
) -> Blob | None:  # fmt: skip
    """PCA shape of one region (its (h, w) uint8 ``mask`` whose top-left pixel is ``at``, at
    the reduced scale), or None if it cannot be a finger."""
    m = cv2.moments(mask, binaryImage=True)
    if m["m00"] <= 0:
        return None
    mu20, mu02, mu11 = m["mu20"] / m["m00"], m["mu02"] / m["m00"], m["mu11"] / m["m00"]
    half_tr, det = 0.5 * (mu20 + mu02), mu20 * mu02 - mu11 * mu11
    root = float(np.sqrt(max(half_tr * half_tr - det, 0.0)))
    lam1, lam2 = half_tr + root, half_tr - root
    # n pixels in a row have variance (n^2 - 1) / 12 about their mean.
    length = float(np.sqrt(12.0 * max(lam1, 0.0) + 1.0)) * scale
    width = float(np.sqrt(12.0 * max(lam2, 0.0) + 1.0)) * scale
    theta = 0.5 * float(np.arctan2(2.0 * mu11, mu20 - mu02))
    major = np.array([np.cos(theta), np.sin(theta)])
    ys, xs = np.nonzero(mask)
    x0, y0 = at
    xs, ys = xs + x0, ys + y0
    mean = np.array([m["m10"] / m["m00"] + x0, m["m01"] / m["m00"] + y0])
    sh, sw = size
    borders = (
        ("left", xs * scale < BORDER_PX, (0.0, 1.0)),
        ("right", (xs + 1) * scale > sw * scale - BORDER_PX, (0.0, 1.0)),
        ("top", ys * scale < BORDER_PX, (1.0, 0.0)),
        ("bottom", (ys + 1) * scale > sh * scale - BORDER_PX, (1.0, 0.0)),
    )
    touched = [(a, t) for _, t, a in borders if t.any()]
    if len(touched) == 1 and length < 2.0 * width:
        # Little of a finger inside one border: its outline is no guide to its direction,
        # the border is (a finger entering the image crosses it; Hough refines).
        along = touched[0][0]
        major = np.array([along[1], along[0]])
        u = (xs - mean[0]) * major[0] + (ys - mean[1]) * major[1]
        v = (ys - mean[1]) * major[0] - (xs - mean[0]) * major[1]
        length = float(np.sqrt(12.0 * float(np.mean(u * u)) + 1.0)) * scale
        width = float(np.sqrt(12.0 * float(np.mean(v * v)) + 1.0)) * scale
    if not p.min_width_px <= width <= p.max_width_px:
        return None
    s = (xs - mean[0]) * major[0] + (ys - mean[1]) * major[1]
    s_lo, s_hi = float(s.min()), float(s.max())
    # A border the blob runs along cuts it lengthwise; one across it cuts an end.
    cut_lo = cut_hi = cut_side = False
    sides: list[str] = []
    for side, touching, along in borders:
        if not touching.any():
            continue
        sides.append(side)
        if abs(major[0] * along[0] + major[1] * along[1]) > 0.7:
            cut_side = True
        elif float(s[touching].mean()) < 0.5 * (s_lo + s_hi):
            cut_lo = True
        else:
            cut_hi = True
    return Blob(
        centre=(mean + 0.5) * scale - 0.5,
        direction=major,
        length_px=length,
        width_px=width,
        s_lo=(s_lo - 0.5) * scale,
        s_hi=(s_hi + 0.5) * scale,
        border_lo=cut_lo,
        border_hi=cut_hi,
        border_side=cut_side,
        darkness=float(rd[ys, xs].max()),
        sides=tuple(sides),
    )
