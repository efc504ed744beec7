"""Sub-pixel boundary points: the 50 % grey-level crossing along a line's normal, and
robust line fits through them.

A profile is sampled (bilinear) from a base point on a Hough line along the normal that
points from the dark finger to the bright outside; the boundary is where it crosses half
way between its own dark and bright ends, so neither the light level nor the background's
grey level enters. Along a pixel axis the samples are the pixels themselves.

The crossing is then refined by the edge's **area** (:func:`_area_centre`): the 50 %
crossing interpolated between two samples is off by up to ~0.05 px depending on the pixel
phase (a blurred edge is curved between its samples), and along a boundary seen obliquely
to the profiles the phase drifts, so the side lines tilt towards the Hough line the
profiles hang from (up to 0.003 of slope on a synthetic edge; in the cell the tip jumped by
0.1-0.2 px per 0.1 mm of hand motion). The area is phase-free for any edge symmetric about
its centre: on exactly known synthetic edges (``tests/unit/features/test_profiles.py``)
the ripple drops from 0.10 to 0.005 px (blur sigma 0.5 px; <= 0.02 up to 1.2 px) and the
tilt to <= 0.0003.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

AREA_REFINEMENT = True
"""After the 50 % crossing, the edge is refined by its area (:func:`_area_centre`) ..."""
AREA_HALF_PX = 3.0
"""... over +-this (at least ``local_px``): a blurred edge's tails reach ~3 sigma + 0.5 px,
and a window that cuts them off where they are not symmetric ripples again."""


def sample(img: np.ndarray, pts: np.ndarray, replicate: bool = False) -> np.ndarray:
    """Bilinear grey levels of the (H, W) ``img`` at points (..., 2); outside the image NaN,
    or (``replicate``) the nearest border pixel's."""
    pts = np.asarray(pts, np.float32)
    flat = pts.reshape(-1, 2)
    src = img if img.dtype == np.float32 else img.astype(np.float32)
    v = cv2.remap(
        src, flat[:, 0].reshape(1, -1), flat[:, 1].reshape(1, -1), cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    ).reshape(pts.shape[:-1])  # fmt: skip
    if replicate:
        return v
    h, w = img.shape
    x, y = pts[..., 0], pts[..., 1]
    inside = (x >= 0) & (y >= 0) & (x <= w - 1) & (y <= h - 1)
    return np.where(inside, v, np.nan)


@dataclass(frozen=True)
class Crossings:
    """Per profile: offset of the crossing along the normal from the base point (px) and the
    profile's contrast; ``ok`` where valid."""

    offset: np.ndarray
    contrast: np.ndarray
    ok: np.ndarray


def crossings(
    img: np.ndarray,
    base: np.ndarray,
    normal: np.ndarray,
    half: int,
    min_contrast: float,
    local_px: float = 2.0,
) -> Crossings:
    """50 % crossings of profiles from ``base`` (N, 2) along ``normal`` (2,) (dark to bright),
    ``half`` px each way.

    First the crossing half way between the profile's dark and bright ends (nearest the
    middle); then, twice, half way between the grey levels ``local_px`` either side of the
    crossing found. For any symmetric edge (blurred or not) that is the same 50 % point,
    but a structure of the background next to the boundary (the dark limb of a cylinder
    behind a finger, a texture line) no longer pulls it outwards."""
    k = np.arange(-half, half + 1, dtype=np.float64)
    pts = base[:, None, :] + k[None, :, None] * normal[None, None, :]
    # A profile running out of the image (a finger cut by the border) continues with the
    # border pixels; the boundary itself (the middle 5 samples) must be inside.
    prof = sample(img, pts, replicate=True).astype(np.float64)  # (N, K)
    core = sample(img, pts[:, max(half - 2, 0) : half + 3], replicate=False)
    n, kk = prof.shape
    m = max(2, kk // 4)
    with np.errstate(invalid="ignore"):
        dark = prof[:, :m].mean(axis=1)
        bright = prof[:, -m:].mean(axis=1)
    contrast = bright - dark
    finite: np.ndarray = np.asarray(np.isfinite(core).all(axis=1))
    ok = finite & (contrast > min_contrast)
    if n and ok.any():
        # Shading (a textured background) varies the contrast; a profile far below the
        # others' crosses something else.
        ok &= contrast > 0.35 * float(np.median(contrast[ok]))
    safe = np.where(finite[:, None], prof, 0.0)
    mid = np.full(n, 0.5 * (kk - 1))
    pos, found = _rising(safe, np.where(finite, 0.5 * (dark + bright), 0.0), mid)
    found &= np.isfinite(pos)
    pos = np.where(found, pos, mid)
    taps = np.array([-0.5, 0.0, 0.5])
    for _ in range(2):
        lo = _interp(safe, pos[:, None] - local_px + taps[None, :]).mean(axis=1)
        hi = _interp(safe, pos[:, None] + local_px + taps[None, :]).mean(axis=1)
        new, f2 = _rising(safe, 0.5 * (lo + hi), pos)
        keep = f2 & np.isfinite(new) & (hi - lo > 0.5 * np.maximum(contrast, 0.0))
        pos = np.where(keep, new, pos)
    if AREA_REFINEMENT:
        for _ in range(2):
            new, f2 = _area_centre(safe, pos, max(local_px, AREA_HALF_PX),
                                   0.5 * np.maximum(contrast, 0.0))  # fmt: skip
            pos = np.where(f2, new, pos)
    ok &= found
    return Crossings(pos - half, contrast, ok)


def _area_centre(
    prof: np.ndarray, pos: np.ndarray, w: float, min_step: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The edge by its area: in the window ``pos`` +- ``w`` of each row of ``prof`` (N, K),
    b - integral of (I - lo) / (hi - lo), lo and hi the levels at the window's ends. For
    an edge symmetric about its centre that is the centre whatever the pixel phase (the
    linear interpolation between two samples of a 50 % crossing is not: a blurred edge is
    curved between its samples, and the bias ripples with a period of one pixel)."""
    taps = np.array([-0.5, 0.0, 0.5])
    lo = _interp(prof, pos[:, None] - w + taps[None, :]).mean(axis=1)
    hi = _interp(prof, pos[:, None] + w + taps[None, :]).mean(axis=1)
    m = max(8, round(16 * w))
    xs = pos[:, None] - w + (np.arange(m) + 0.5)[None, :] * (2.0 * w / m)
    step = hi - lo
    ok = step > min_step
    frac = (_interp(prof, xs) - lo[:, None]).mean(axis=1) / np.where(ok, step, 1.0)
    new = pos + w - 2.0 * w * frac
    ok &= np.isfinite(new) & (np.abs(new - pos) < 1.0)
    ok &= (pos - w - 0.5 >= 0) & (pos + w + 0.5 <= prof.shape[1] - 1)
    return new, ok


def steepness(img: np.ndarray, pts: np.ndarray, normal: np.ndarray, half: int) -> np.ndarray:
    """Edge sharpness at boundary points (N, 2): the steepest step of the PIXEL profile
    (along the image axis nearest the boundary's ``normal``, no interpolation) over the
    profile's contrast: 1 for a step edge, about 1 / (2.5 sigma) for a Gaussian blur of
    sigma px. NaN where the profile leaves the image."""
    h, w = img.shape
    k = np.arange(-half, half + 1)
    c = np.rint(pts).astype(np.int64)
    if abs(normal[0]) >= abs(normal[1]):
        xs, ys = c[:, 0:1] + k[None, :], np.repeat(c[:, 1:2], k.size, axis=1)
    else:
        xs, ys = np.repeat(c[:, 0:1], k.size, axis=1), c[:, 1:2] + k[None, :]
    ok = (xs.min(axis=1) >= 0) & (ys.min(axis=1) >= 0)
    ok &= (xs.max(axis=1) < w) & (ys.max(axis=1) < h)
    prof = img[np.clip(ys, 0, h - 1), np.clip(xs, 0, w - 1)].astype(np.float64)
    m = max(2, k.size // 4)
    contrast = np.abs(prof[:, -m:].mean(axis=1) - prof[:, :m].mean(axis=1))
    steep = np.abs(np.diff(prof, axis=1)).max(axis=1) / np.maximum(contrast, 1e-9)
    return np.where(ok & (contrast > 0), steep, np.nan)


def _interp(prof: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Linear interpolation of each row of ``prof`` (N, K) at positions ``x`` (N, J)."""
    kk = prof.shape[1]
    x = np.clip(x, 0.0, kk - 1.0)
    i = np.minimum(np.floor(x).astype(np.int64), kk - 2)
    f = x - i
    r = np.arange(prof.shape[0])[:, None]
    return (1.0 - f) * prof[r, i] + f * prof[r, i + 1]


def _rising(prof: np.ndarray, thr: np.ndarray, near: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel index (N,) of each row's rising crossing of ``thr`` (N,) nearest ``near``
    (N,), and whether there is one."""
    n, kk = prof.shape
    above = prof > thr[:, None]
    rising = above[:, 1:] & ~above[:, :-1]
    dist = np.where(rising, np.abs(np.arange(kk - 1)[None, :] + 0.5 - near[:, None]), np.inf)
    i = np.argmin(dist, axis=1)
    rows = np.arange(n)
    found = np.isfinite(dist[rows, i])
    v0, v1 = prof[rows, i], prof[rows, i + 1]
    den = np.where(np.abs(v1 - v0) > 1e-9, v1 - v0, 1.0)
    return i + (thr - v0) / den, found


@dataclass(frozen=True)
class LineFit:
    """v = a u + b through points (u, v) of a boundary, with its quality."""

    a: float
    b: float
    n: int
    """Inliers kept."""
    tried: int
    """Profiles sampled."""
    rms: float
    """RMS residual of the inliers, px."""

    def at(self, u: float | np.ndarray) -> float | np.ndarray:
        return self.a * u + self.b


def fit_line(u: np.ndarray, v: np.ndarray, tried: int, min_points: int = 3) -> LineFit | None:
    """Least squares v = a u + b with outliers (a notch, a distractor) trimmed."""
    if u.size < min_points:
        return None
    keep = np.ones(u.size, bool)
    coef = np.zeros(2)
    for _ in range(3):
        A = np.column_stack([u[keep], np.ones(int(keep.sum()))])
        coef, *_ = np.linalg.lstsq(A, v[keep], rcond=None)
        r = v - (coef[0] * u + coef[1])
        scale = 1.4826 * float(np.median(np.abs(r[keep])))
        new = np.abs(r) <= max(3.0 * scale, 0.3)
        if new.sum() < min_points or (new == keep).all():
            break
        keep = new
    r = v[keep] - (coef[0] * u[keep] + coef[1])
    rms = float(np.sqrt(np.mean(r * r))) if r.size else 0.0
    return LineFit(float(coef[0]), float(coef[1]), int(keep.sum()), tried, rms)
