"""Hand-tip detector of Section 4 (Fig. 3), at any orientation and light level.

1. Finger candidates: dark elongated regions, thresholds from the image (:mod:`.blobs`).
2. Two of them form the gripper; the image decides which end is the tip (:mod:`.pairing`).
3. The boundaries of the fingers are extracted by a Hough transform on the pair's edges
   (:mod:`.hough`): four side lines and the end straight line, each then refined to
   sub-pixel by the 50 % grey-level crossing along the Hough line's normal and a line fit
   (:mod:`.profiles`).
4. The virtual hand axis (the mean of the four side lines; of the inner pair when the
   border cuts a finger's outer side; :mod:`.boundaries`) meets the end straight line in the
   hand tip, the middle point between the two finger tips. With a flat end face the
   outline's end is the face's edge nearest the camera (its lower edge for cameras above
   the fingers); the tip is moved up the axis to the face's middle by
   ``end_face_depth_mm / 2 * sin(view_elevation_deg)`` (0 for knife edges, the default).
5. Verified, and adjusted where lines and template disagree by more than 3 px, by
   normalised cross correlation with the finger-tip template (:mod:`.template`), scaled by
   the measured finger centre distance and turned by the measured axis: acquired from an
   image at set-up when available, drawn until then.

Several candidate pairs (dark bars in the background) are all measured: a pair whose tip
end the palm decided beats one oriented by the border, which beats one oriented by the
prior; then the confidence, weighed by the palm's step and the width's closeness to the
expected one, decides.

Confidence = NCC score x exp(-(fit RMS / fit_scale)^2) x the fraction of profiles that
were inliers: near 1 for clean, straight, well-matched boundaries; it falls with noise,
clutter on a boundary and a poor match. Every failure is an honest "not found" with the
reason; where the image border is the cause (the tips beyond it, a finger beyond it with
only its partner or a sliver in view, too little of the tips inside to verify) the reason
says "fingers cut by the border (left)" naming the border(s): left, right, top, bottom, so
that a controller knows which way the hand left. What the border leaves of a finger entering
the image is a candidate down to 0.6 finger widths long, if it is as black as the fingers.
Image coordinates: x right, y down, (0, 0) the centre of the top-left pixel.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import services.features.handtip.boundaries as boundaries
from services.features.handtip.blobs import Blob, border_sides, find_blobs, named
from services.features.handtip.pairing import Frame, Pair, candidate_pairs, orient
from services.features.handtip.params import HandTipParams
from services.features.handtip.profiles import LineFit
from services.features.handtip.template import (
    TemplateError,
    TipTemplate,
    draw_template,
    extract_template,
    match_template,
)
from services.features.types import PointResult

_RANK = {"palm": 2, "border": 1, "prior": 0}


class HandTipDetector:
    """``detect(img)`` on a (H, W) uint8 image. One instance per camera: it keeps the
    camera's acquired template and the last finger width and direction it measured (which
    only choose the search scale first and break a tie about the tip end). Safe to call from
    several threads (the state is replaced, never mutated)."""

    def __init__(self, params: HandTipParams | None = None) -> None:
        self.p = params or HandTipParams()
        self.template: TipTemplate | None = None
        self._last: tuple[float, np.ndarray] | None = None  # (width px, direction)

    # ------------------------------------------------------------------ state

    def acquire_template(self, img: np.ndarray, result: PointResult) -> TipTemplate:
        """Take the template from ``img`` around the confident detection ``result`` (of this
        image) and use it from now on. Raises TemplateError if the detection is not usable."""
        tpl = self.template_from(img, result)
        self.template = tpl
        return tpl

    def template_from(self, img: np.ndarray, result: PointResult) -> TipTemplate:
        """The template :meth:`acquire_template` would take, without using it."""
        p = self.p
        if not result.found or result.confidence < p.min_acquire_confidence:
            raise TemplateError(
                f"a template needs a hand tip found with confidence >= "
                f"{p.min_acquire_confidence:.2f}, got found={result.found} "
                f"confidence={result.confidence:.2f} ({result.reason}); hold the hand still "
                "with both finger tips in view (e.g. at the working-space centre) and acquire "
                "again"
            )
        d = np.array([np.cos(result.direction_rad), np.sin(result.direction_rad)])
        tpl = extract_template(
            img, np.array([result.x_px, result.y_px]), d, result.finger_width_px,
            result.gap_px, result.finger_length_px,
        )  # fmt: skip
        if tpl is None:
            raise TemplateError(
                "the finger tips are too close to the image border for a template; move the "
                "hand towards the image centre and acquire again"
            )
        return tpl

    def forget(self) -> None:
        """Drop the tracking state (width, direction); the template stays."""
        self._last = None

    # ------------------------------------------------------------------ detection

    def detect(self, img: np.ndarray) -> PointResult:
        if img.ndim != 2 or img.dtype != np.uint8:
            return PointResult(
                False, reason=f"need a (H, W) uint8 image, got {img.shape} {img.dtype}"
            )
        last = self._last
        width = last[0] if last is not None else self.p.expected_width_px
        prior = last[1] if last is not None else None
        imgf = img.astype(np.float32)  # sampled with sub-pixel interpolation many times
        reasons: list[str] = []
        # Said only if nothing better: a lone finger at the border, and border failures of
        # pairs not as black as the fingers (a background structure the border cuts).
        hints: list[str] = []
        weak: list[str] = []
        tried: set[int] = set()
        for w in (width, 2.5 * width, 0.45 * width):
            scale = _scale_for(w)
            if scale in tried:
                continue
            tried.add(scale)
            stubs: list[Blob] = []
            blobs = find_blobs(img, self.p, scale, w, stubs)
            pairs = candidate_pairs(blobs, self.p, w)
            lone = _lone_finger_reason(blobs, stubs, img.shape, w, self.p)
            if lone:
                hints.append(lone)
            if not pairs:
                reasons.append(_no_pair_reason(blobs))
                continue
            # Real fingers hang from a palm: a pair whose tip end the palm (or the border)
            # decided beats one that only the prior oriented; then the confidence, weighed
            # by how clearly a palm closes the gap and how near the width is to the
            # expected one, decides (dark bars in the background can look as finger-like).
            found: list[tuple[int, float, PointResult]] = []
            for _, f, g in pairs:
                black = min(f.darkness, g.darkness) >= self.p.black_darkness
                pair = orient(imgf, f, g, self.p, prior)
                if isinstance(pair, str):
                    _note(pair, black, reasons, weak)
                    continue
                try:
                    r = self._measure(img, imgf, pair)
                except boundaries.NotMeasured as exc:
                    _note(str(exc), black, reasons, weak)
                    continue
                if r.found:
                    palm = min(1.0, pair.palm_step / 0.3) if pair.how == "palm" else 1.0
                    near = float(np.exp(-0.5 * abs(np.log(r.finger_width_px / w))))
                    found.append((_RANK[pair.how], r.confidence * palm * near, r))
                else:
                    reasons.append(r.reason)
            if found:
                r = max(found, key=lambda x: (x[0], x[1]))[2]
                d = np.array([np.cos(r.direction_rad), np.sin(r.direction_rad)])
                self._last = (r.finger_width_px, d)
                return r
            if any("cut by the border" in x for x in reasons):
                break  # the fingers are here, their ends are not: no other scale has them
        return PointResult(False, reason=_best_reason(reasons + hints + weak))

    # ------------------------------------------------------------------ one pair

    def _measure(self, img: np.ndarray, imgf: np.ndarray, pair: Pair) -> PointResult:
        """``img`` (H, W) uint8 and the same as float32 ``imgf``."""
        p = self.p
        fr = pair.frame
        bd = boundaries.measure(img, imgf, pair, p)
        (a_ax, b_ax), end, sides, steep = bd.axis, bd.end, bd.sides, bd.steepness
        # Hand tip: t = a_ax s + b_ax meets s = c t + g.
        den = 1.0 - end.a * a_ax
        if abs(den) < 1e-6:
            raise boundaries.NotMeasured("hand axis parallel to the end line")
        s_tip = (end.a * b_ax + end.b) / den
        width = boundaries.width_at(sides, s_tip, pair.width)
        # Up the axis from the outline's end to the end face's middle (0 for knife edges).
        s_tip -= _end_face_shift(p, width) / float(np.hypot(1.0, a_ax))
        tip = fr.xy(s_tip, a_ax * s_tip + b_ax)
        d_axis = fr.d + a_ax * fr.e
        d_axis /= np.linalg.norm(d_axis)
        gap = boundaries.gap_at(sides, s_tip, abs(pair.b.t_centre - pair.a.t_centre) - width)
        fits = [f for f in sides.values() if f is not None] + [end]
        n_in = sum(f.n for f in fits)
        rms = float(np.sqrt(sum(f.n * f.rms**2 for f in fits) / max(n_in, 1)))
        support = n_in / max(sum(f.tried for f in fits), 1)
        length = pair.length
        extra: dict[str, Any] = dict(
            finger_ends_px=_finger_ends(fr, sides, end, s_tip),
            direction_rad=float(np.arctan2(d_axis[1], d_axis[0])),
            finger_width_px=float(width),
            gap_px=float(gap),
            finger_length_px=float(length),
            fit_rms_px=rms,
        )
        tpl = self.template
        note = "acquired template"
        if tpl is not None:
            ratio = ((gap + width) / width) / ((tpl.gap_px + tpl.width_px) / tpl.width_px)
            if abs(ratio - 1.0) > p.template_gap_tolerance:
                tpl, note = None, "drawn template (opening differs from the acquired one)"
        if tpl is None:
            tpl = draw_template(width, gap, length)
            note = note if note.startswith("drawn") else "drawn template"
        m = match_template(imgf, tpl, tip, d_axis, gap + width, p.ncc_search_px)
        if m is None:
            near = named(border_sides(tip[None, :], img.shape, 2.0 * (gap + width)))
            raise boundaries.NotMeasured(
                f"fingers cut by the border{near}: too little of the finger tips inside the "
                "image for template verification"
            )
        score, ncc_xy, searched = m
        sharp = float(np.median(steep)) if steep else 0.0
        conf = float(np.clip(score, 0.0, 1.0) * np.exp(-((rms / p.fit_scale_px) ** 2)) * support)
        x, y = float(tip[0]), float(tip[1])
        how = f"{note}, tip end by {pair.how}, fit {rms:.2f} px"
        if conf < p.min_confidence:
            return PointResult(False, x, y, conf, f"template match {score:.2f} too weak "
                               f"or boundaries too ragged ({how})", sharp, **extra)
        off = float(np.hypot(ncc_xy[0] - x, ncc_xy[1] - y))
        if off <= p.ncc_adjust_px or not searched:
            return PointResult(True, x, y, conf, f"lines, verified by NCC ({score:.2f}, "
                               f"{off:.2f} px; {how})", sharp, **extra)
        if score >= p.ncc_min_adjust_score:
            return PointResult(True, float(ncc_xy[0]), float(ncc_xy[1]), conf,
                               f"adjusted by NCC by {off:.2f} px ({how})", sharp, **extra)
        return PointResult(False, x, y, conf, f"lines and template disagree by {off:.1f} px "
                           f"({how})", sharp, **extra)


# ---------------------------------------------------------------------- helpers


def _finger_ends(fr: Frame, sides: dict[str, LineFit | None], end: LineFit, s0: float
                 ) -> tuple[float, ...]:  # fmt: skip
    """(xa, ya, xb, yb): where each finger's middle line meets the end line s = c t + g
    (empty when a finger's outer side was not measured)."""
    out: list[float] = []
    for out_k, in_k in (("a_out", "a_in"), ("b_out", "b_in")):
        o, i = sides[out_k], sides[in_k]
        if o is None or i is None:
            return ()
        s = s0
        for _ in range(2):  # the end line is nearly across the fingers: converges at once
            t = 0.5 * (float(o.at(s)) + float(i.at(s)))
            s = end.a * t + end.b
        out.extend(float(v) for v in fr.xy(s, t))
    return tuple(out)


def _scale_for(width_px: float) -> int:
    """Search resolution for fingers ``width_px`` wide: 2..6 px wide at the reduced scale."""
    return int(np.clip(2 ** np.floor(np.log2(max(width_px, 1.0) / 3.0)), 1, 8))


def _no_pair_reason(blobs: list[Blob]) -> str:
    if len(blobs) < 2:
        return f"{len(blobs)} finger-like dark region(s), need two"
    return f"no two of {len(blobs)} dark regions form a pair of fingers"


def _note(reason: str, black: bool, reasons: list[str], weak: list[str]) -> None:
    """A pair's failure: to ``weak`` if it blames the border for a pair less black than the
    fingers (it must not hide a lone real finger's border, nor stop the search)."""
    (reasons if black or "cut by the border" not in reason else weak).append(reason)


def _lone_finger_reason(
    blobs: list[Blob], stubs: list[Blob], shape: tuple[int, ...], width_px: float,
    p: HandTipParams,
) -> str:  # fmt: skip
    """Why no pair is whole when the border takes a finger: a finger candidate (or a stub
    of one) touching the border, or lying within a gripper's span of it across its length
    (its partner would be beyond); "" when no region looks like that. Names the border(s)
    for a controller: the hand is to be brought back from that side."""
    best: tuple[float, tuple[str, ...]] | None = None
    for i, b in enumerate([*blobs, *stubs]):
        if b.border_side and b.width_px <= 0.8 * width_px and b.length_px >= 3.5 * width_px:
            # A sliver of a finger the border runs along: narrower than a finger, about as
            # long (6.5 widths), lighter the thinner it is (its pixels partly background).
            if b.darkness < 0.65 * p.black_darkness:
                continue
        elif b.darkness < p.black_darkness or not 0.4 <= b.width_px / width_px <= 2.5:
            continue
        sides = b.sides
        if not sides and i < len(blobs):
            # Across its length the partner is at most a gap and a width away.
            e = np.array([b.direction[1], -b.direction[0]])
            reach = (p.max_gap_widths + 1.5) * max(b.width_px, 0.5 * width_px)
            reach = min(reach, 4.0 * max(b.width_px, width_px) + b.width_px)
            ends = np.array([b.centre + reach * e, b.centre - reach * e])
            sides = border_sides(ends, shape, 0.0)
        if not sides:
            continue
        if best is None or b.darkness > best[0]:
            best = (b.darkness, sides)
    if best is None:
        return ""
    return (f"fingers cut by the border{named(best[1])}: a finger-like region at the border, "
            "its partner outside the image")


def _best_reason(reasons: list[str]) -> str:
    """The most specific failure: measured pairs beat missing pairs."""
    if not reasons:
        return "no finger-like dark regions"
    for key in ("cut by the border", "template", "Hough", "end", "boundary"):
        for r in reasons:
            if key in r:
                return r
    return reasons[0]


def _end_face_shift(p: HandTipParams, width_px: float) -> float:
    """Pixels from the outline's end (the end face's near edge) up to the face's middle."""
    if p.end_face_depth_mm <= 0:
        return 0.0
    px_per_mm = width_px / p.finger_width_mm
    return 0.5 * p.end_face_depth_mm * np.sin(np.radians(p.view_elevation_deg)) * px_per_mm
