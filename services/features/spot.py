"""Light-spot detector (Section 10's goal marker) that a specular highlight cannot fool.

Two ways, both scoring every candidate and reporting a confidence that falls when
candidates compete (never 1.0 by construction):

* With a spot-off reference frame (same head pose, the spot switched off): the spot is
  what the difference spot-on minus spot-off shows. Highlights, bright objects and texture
  are in both frames and cancel; what remains (the spot, and anything that moved) is scored
  by shape.
* Without one: bright, compact, small blobs that stand out of their surroundings (above
  a local background: a grey-level closing then opening wider than the spot, which keeps
  large bright areas and fills dark things such as the fingers),
  each scored by size, roundness, solidity, contrast against the ring around it and that
  ring's uniformity. A highlight on a shiny object can look exactly like the spot: then two
  candidates score alike, the confidence falls towards 0 and the spot is "not found"
  rather than a wrong goal.

Confidence = best score x (1 - second best / best). The centre is the centroid of the
blob's grey levels above its ring's level (for the difference image: of the difference),
which for a sensor that integrates over each pixel is the centroid of the spot's coverage.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from services.features.types import PointResult

SATURATED = 250
"""Grey level from which a pixel counts as saturated."""


@dataclass(frozen=True)
class SpotParams:
    min_area_px: int = 3
    max_area_px: int = 2000
    """A light spot covers this many pixels at most (full resolution)."""
    min_contrast: float = 30.0
    """Grey levels the spot stands out of its ring (or of the reference) at least."""
    noise_factor: float = 6.0
    """... and at least this many times the image noise (robust estimate)."""
    min_roundness: float = 0.45
    """Minor over major axis of the blob at which the roundness factor reaches 0."""
    spot_area_px: float = 40.0
    """Expected area of the spot (the 8 mm spot at 1.4 m through the 17 mm lens: 38-45 px;
    zoom changes it by up to 3x) ..."""
    spot_area_spread: float = 4.0
    """... and the factor off it at which the size score is exp(-1/2) (0.61)."""
    min_confidence: float = 0.4
    """Below this the spot is not found (ambiguous or not spot-like)."""
    opening_px: int = 31
    """Width of the background's grey-level closing and opening (full resolution): wider
    than any spot and than a finger."""


@dataclass(frozen=True)
class _Candidate:
    score: float
    x: float
    y: float
    area: int
    why: str


def detect_light_spot(
    img: np.ndarray, reference: np.ndarray | None = None, params: SpotParams | None = None
) -> PointResult:
    """The light spot in the (H, W) uint8 ``img``; ``reference`` = the same view with the
    spot off (H, W) uint8, or None.

    With a reference, the spot is what got brighter. Where the arm stood in front of the
    spot when the reference was taken and has moved away since, what got brighter is the
    spot merged with the background the arm uncovered (an elongated blob, refused on
    shape); then the spot is looked for as a bright compact blob in the image alone, and
    taken only if the reference does not show it there (at least ``min_contrast`` darker):
    a highlight, in both frames, still cannot pass.
    """
    p = params or SpotParams()
    if img.ndim != 2 or img.dtype != np.uint8:
        return PointResult(False, reason=f"need a (H, W) uint8 image, got {img.shape} {img.dtype}")
    if reference is not None and reference.shape != img.shape:
        return PointResult(
            False, reason=f"reference {reference.shape} does not match the image {img.shape}"
        )
    found = _detect(img, reference, p)
    if found.found or reference is None:
        return found
    alone = _detect(img, None, p)
    if not alone.found:
        return found
    x, y = round(alone.x_px), round(alone.y_px)
    h, w = img.shape
    win = (slice(max(y - 1, 0), min(y + 2, h)), slice(max(x - 1, 0), min(x + 2, w)))
    gain = float(np.median(img[win].astype(np.int16) - reference[win].astype(np.int16)))
    if gain < p.min_contrast:
        return found
    return PointResult(
        True, alone.x_px, alone.y_px, alone.confidence,
        f"{alone.reason}; {gain:.0f} grey levels brighter than in the spot-off reference (the"
        f" difference alone failed: {found.reason})",
    )  # fmt: skip


def _detect(img: np.ndarray, reference: np.ndarray | None, p: SpotParams) -> PointResult:
    h, w = img.shape
    n = p.opening_px // 2 | 1
    k = cv2.getStructuringElement(cv2.MORPH_RECT, (n, n))
    if reference is not None:
        diff = cv2.subtract(img, reference)  # saturating: only what got brighter
        # What got brighter over a large area is the background where the arm was when
        # the reference was taken (the arm has moved away since): an opening wider than
        # the spot keeps those areas and drops the spot, so the spot stays a small blob
        # on top of them rather than merging into one (at half resolution, as below).
        half = cv2.resize(diff, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        bg = cv2.morphologyEx(half, cv2.MORPH_OPEN, k)
        signal = cv2.subtract(diff, cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR))
        how = "spot-on minus spot-off"
    else:
        # Local background: a closing fills dark things (the fingers, which the spot sits
        # between at the end of a servo), then an opening removes small bright ones.
        # Half resolution is plenty for a background (and four times cheaper).
        half = cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        bg = cv2.morphologyEx(cv2.morphologyEx(half, cv2.MORPH_CLOSE, k), cv2.MORPH_OPEN, k)
        signal = cv2.subtract(img, cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR))
        how = "bright compact blob"
    noise = _noise_sigma(img)
    thr = max(p.min_contrast, p.noise_factor * noise)
    mask = (signal > thr).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return PointResult(False, reason=f"no {how} {thr:.0f} grey levels above its surroundings")
    area = stats[:, cv2.CC_STAT_AREA]
    bw, bh = stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]
    # Cheap shape gate first (a disc fills 79 % of its box, any roundish blob over 40 %):
    # edges and streaks of bright objects never reach the full scoring.
    compact = (area >= 0.4 * bw * bh) & (np.minimum(bw, bh) >= 0.4 * np.maximum(bw, bh))
    sized = np.flatnonzero((area >= p.min_area_px) & (area <= p.max_area_px) & compact)
    sized = sized[sized > 0]
    if sized.size == 0:
        return PointResult(
            False, reason=f"no {how} of a light spot's size ({p.min_area_px}..{p.max_area_px} px)"
        )
    # The brightest few (a textured table gives many faint ones) are scored.
    peaks = np.array([_peak(signal, stats[i]) for i in sized])
    cands: list[_Candidate] = []
    for i in sized[np.argsort(peaks)[::-1][:8]]:
        c = _score(img, signal, labels, stats, int(i), p, reference)
        if c is not None:
            cands.append(c)
    if not cands:
        return PointResult(False, reason=f"no {how} of a light spot's size and shape")
    cands.sort(key=lambda c: c.score, reverse=True)
    best = cands[0]
    second = cands[1].score if len(cands) > 1 else 0.0
    conf = float(best.score * (1.0 - second / best.score)) if best.score > 0 else 0.0
    rivals = f", {len(cands) - 1} rival(s), next score {second:.2f}" if len(cands) > 1 else ""
    reason = f"{how} of {best.area} px, score {best.score:.2f} ({best.why}){rivals}"
    if conf < p.min_confidence:
        hint = "" if reference is not None else "; a spot-off reference frame would settle it"
        return PointResult(
            False, best.x, best.y, conf, f"light spot ambiguous or not spot-like: {reason}{hint}"
        )
    return PointResult(True, best.x, best.y, conf, reason)


def _peak(signal: np.ndarray, stat: np.ndarray) -> float:
    x, y, w, h = (int(v) for v in stat[:4])
    return float(signal[y : y + h, x : x + w].max())


def _noise_sigma(img: np.ndarray) -> float:
    """Robust sensor-noise estimate (grey levels) from the horizontal pixel differences."""
    d = np.diff(img[::8, ::2].astype(np.int16), axis=1)
    return float(1.4826 * np.median(np.abs(d)) / np.sqrt(2.0))


def _score(
    img: np.ndarray, signal: np.ndarray, labels: np.ndarray, stats: np.ndarray, i: int,
    p: SpotParams, reference: np.ndarray | None,
) -> _Candidate | None:  # fmt: skip
    differenced = reference is not None
    x, y, w, h, area = (int(v) for v in stats[i])
    if area < p.min_area_px or area > p.max_area_px:
        return None
    H, W = img.shape
    r_eq = float(np.sqrt(area / np.pi))
    pad = int(np.ceil(r_eq)) + 6
    x0, y0, x1, y1 = max(x - pad, 0), max(y - pad, 0), min(x + w + pad, W), min(y + h + pad, H)
    lab = labels[y0:y1, x0:x1] == i
    sig = signal[y0:y1, x0:x1].astype(np.float64)
    win = img[y0:y1, x0:x1].astype(np.float64)
    # The ring: 2 .. 5 px outside the blob.
    blob8 = lab.astype(np.uint8)
    near = cv2.dilate(blob8, np.ones((5, 5), np.uint8)).astype(bool)
    far = cv2.dilate(blob8, np.ones((11, 11), np.uint8)).astype(bool)
    ring = far & ~near
    if ring.sum() < 8:
        return None
    ring_level = float(np.median(win[ring]))
    ring_spread = float(np.median(np.abs(win[ring] - ring_level)))
    peak = float(np.percentile(win[lab], 90))
    contrast = (peak - ring_level) if not differenced else float(np.percentile(sig[lab], 90))
    if contrast <= p.min_contrast:
        return None
    # Shape: roundness (minor / major axis) and solidity (area / convex hull area).
    m = cv2.moments(blob8, binaryImage=True)
    mu20, mu02, mu11 = m["mu20"] / m["m00"], m["mu02"] / m["m00"], m["mu11"] / m["m00"]
    half_tr, det = 0.5 * (mu20 + mu02), mu20 * mu02 - mu11 * mu11
    root = float(np.sqrt(max(half_tr * half_tr - det, 0.0)))
    lam1, lam2 = half_tr + root + 1 / 12, max(half_tr - root, 0.0) + 1 / 12
    roundness = float(np.sqrt(lam2 / lam1))
    pts = cv2.findNonZero(blob8)
    hull = float(cv2.contourArea(cv2.convexHull(pts))) if pts is not None else 0.0
    solidity = min(1.0, area / hull) if hull > 0 else 1.0
    # Every factor is smooth and below 1 for any real blob: the score grades, it does not
    # pass or fail.
    f_round = float(np.clip((roundness - p.min_roundness) / (1.0 - p.min_roundness), 0.0, 1.0))
    f_solid = float(np.clip((solidity - 0.6) / 0.4, 0.0, 1.0)) if area >= 12 else 0.9
    # Against its ring: the spot is much brighter than a uniform ring; a highlight sits on
    # a shaded, structured object.
    f_contrast = 1.0 - float(np.exp(-contrast / (2.0 * p.min_contrast)))
    f_ring = float(np.clip(1.0 - ring_spread / max(0.2 * contrast, 1.0), 0.0, 1.0))
    # Size: a log-normal prior about the expected area (a few pixels are a glint, a few
    # hundred a lit patch of the arm); a blob on the border may be cut (its centre too).
    f_size = float(np.exp(-0.5 * (np.log(area / p.spot_area_px) / np.log(p.spot_area_spread)) ** 2))
    f_edge = 0.5 if x <= 0 or y <= 0 or x + w >= W or y + h >= H else 1.0
    # The ring is a weak cue (the spot between the dark fingers has a mixed ring too).
    score = f_round * f_solid * f_size * f_edge * (0.5 + 0.5 * f_contrast)
    score *= 0.75 + 0.25 * f_ring
    if score <= 0:
        return None
    # Centre: centroid of the signal over the blob grown by 2 px.
    grown = cv2.dilate(blob8, np.ones((5, 5), np.uint8)).astype(bool)
    ys, xs = np.mgrid[y0:y1, x0:x1]
    if reference is not None:
        above = sig
        if float(np.mean(win[lab] >= SATURATED)) >= 0.3:
            # A saturating spot: pixel = background + coverage (255 - background), so the
            # difference over (255 - reference) is the coverage, whatever the texture.
            above = sig / np.maximum(255.0 - reference[y0:y1, x0:x1].astype(np.float64), 1.0)
    else:
        # Above the ring's bright end: a background with structure (an edge, the dark
        # fingers) then weighs nothing; the spot's faint rim is left out all round alike.
        above = win - float(np.percentile(win[ring], 90))
    wgt = np.where(grown, np.clip(above, 0.0, None), 0.0)
    s = float(wgt.sum())
    if s <= 0:
        return None
    cx, cy = float((wgt * xs).sum() / s), float((wgt * ys).sum() / s)
    why = (f"round {roundness:.2f}, solid {solidity:.2f}, contrast {contrast:.0f}, "
           f"ring spread {ring_spread:.1f}")  # fmt: skip
    return _Candidate(score, cx, cy, area, why)
