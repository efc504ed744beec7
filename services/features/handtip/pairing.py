"""Two finger candidates that form a gripper, and which of their ends is the tip.

A pair is two parallel dark regions of similar length and width, side by side with a gap,
their ends level. Its frame: ``d`` along the fingers TOWARDS THE TIP, ``e`` across (``d``
turned so that (e, d) is as (x, y) in the image: e = (d_y, -d_x)); ``s`` and ``t`` are
coordinates along ``d`` and ``e`` from the frame's origin. Nothing assumes an orientation in
the image: which end is the tip is decided from the image,

1. by the border: an end cut by the image border is the palm's (fingers entering the image)
   unless the palm is visible at the other end, then the tips are cut off;
2. by the palm: the gap between the fingers is closed by the palm at the palm end (a step
   across the gap, the same all across it, right on the fingers' end line), open at the tip
   end; an end the image border leaves no room beyond shows nothing either way, and the
   other end decides if it clearly shows the palm;
3. by the prior (the direction last measured, else "down the image") when both ends look
   alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.features.handtip.blobs import Blob, named
from services.features.handtip.params import HandTipParams
from services.features.handtip.profiles import sample


@dataclass(frozen=True)
class Frame:
    """The pair's frame in the image: p = origin + s d + t e."""

    origin: np.ndarray
    d: np.ndarray
    e: np.ndarray

    @staticmethod
    def make(origin: np.ndarray, d: np.ndarray) -> Frame:
        d = d / np.linalg.norm(d)
        return Frame(np.asarray(origin, float), d, np.array([d[1], -d[0]]))

    def st(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, t) of image points (N, 2)."""
        rel = np.asarray(pts, float) - self.origin
        return rel @ self.d, rel @ self.e

    def xy(self, s: np.ndarray | float, t: np.ndarray | float) -> np.ndarray:
        """Image points (N, 2) (or (2,)) of frame coordinates."""
        s_, t_ = np.asarray(s, float), np.asarray(t, float)
        return self.origin + s_[..., None] * self.d + t_[..., None] * self.e


@dataclass(frozen=True)
class Finger:
    """One finger in its pair's frame."""

    t_centre: float
    width: float
    s_palm: float
    s_tip: float
    cut_side: bool
    """The border cuts the finger lengthwise (one side line may be missing)."""
    cut_palm: bool = False
    """The border cuts the finger's palm end (it enters the image there)."""


@dataclass(frozen=True)
class Pair:
    frame: Frame
    a: Finger
    """The finger at smaller t."""
    b: Finger
    how: str
    """How the tip end was decided (border, palm, prior)."""
    palm_step: float = 0.0
    """Step across the gap beyond the palm end minus that beyond the tip end, relative to
    the finger contrast (about 0.4 for the real palm; 0 when not decided by the palm)."""

    @property
    def width(self) -> float:
        return 0.5 * (self.a.width + self.b.width)

    @property
    def length(self) -> float:
        return 0.5 * (self.a.s_tip - self.a.s_palm + self.b.s_tip - self.b.s_palm)


def candidate_pairs(
    blobs: list[Blob], p: HandTipParams, width_px: float
) -> list[tuple[float, Blob, Blob]]:
    """Pairs of blobs that could be the two fingers, best (lowest score) first; among equally
    good pairs the one nearer the expected finger width ``width_px``."""
    out: list[tuple[float, Blob, Blob]] = []
    for i, f in enumerate(blobs):
        for g in blobs[i + 1 :]:
            score = _pair_score(f, g, p)
            if score is not None:
                w = 0.5 * (f.width_px + g.width_px)
                out.append((score + 0.5 * abs(float(np.log(w / width_px))), f, g))
    out.sort(key=lambda x: x[0])
    return out[: p.max_pairs]


def _aligned(f: Blob, g: Blob) -> np.ndarray:
    """g's direction flipped to agree with f's."""
    return g.direction if float(f.direction @ g.direction) >= 0 else -g.direction


def _ends(b: Blob, d: np.ndarray, origin: np.ndarray) -> tuple[float, float, bool, bool]:
    """(lo, hi, border_lo, border_hi) of blob b along d from origin."""
    c = float((b.centre - origin) @ d)
    if float(b.direction @ d) >= 0:
        return c + b.s_lo, c + b.s_hi, b.border_lo, b.border_hi
    return c - b.s_hi, c - b.s_lo, b.border_hi, b.border_lo


def _pair_score(f: Blob, g: Blob, p: HandTipParams) -> float | None:
    gd = _aligned(f, g)
    angle = float(np.arccos(np.clip(abs(float(f.direction @ g.direction)), 0.0, 1.0)))
    if angle > np.radians(p.max_angle_deg):
        return None
    d = f.direction + gd
    d /= np.linalg.norm(d)
    e = np.array([d[1], -d[0]])
    cut = f.border_side or g.border_side or f.border_lo or f.border_hi
    cut = cut or g.border_lo or g.border_hi
    wr = max(f.width_px, g.width_px) / min(f.width_px, g.width_px)
    width = max(f.width_px, g.width_px) if cut else 0.5 * (f.width_px + g.width_px)
    if wr > p.max_width_ratio and not (f.border_side or g.border_side):
        return None
    # Both fingers are the same black: alike dark against their surroundings (a shaded
    # limb of the arm behind them is not).
    if max(f.darkness, g.darkness) > p.max_darkness_ratio * min(f.darkness, g.darkness):
        return None
    lr = max(f.length_px, g.length_px) / min(f.length_px, g.length_px)
    if lr > p.max_length_ratio and not cut:
        return None
    sep = abs(float((g.centre - f.centre) @ e))
    gap = sep - width
    if not p.min_gap_widths * width <= gap <= p.max_gap_widths * width:
        return None
    lo_f, hi_f, blo_f, bhi_f = _ends(f, d, f.centre)
    lo_g, hi_g, blo_g, bhi_g = _ends(g, d, f.centre)
    length = max(f.length_px, g.length_px)
    off_lo = 0.0 if (blo_f or blo_g) else abs(lo_f - lo_g)
    off_hi = 0.0 if (bhi_f or bhi_g) else abs(hi_f - hi_g)
    # A finger cut lengthwise ends where the border leaves it, at one end: the other
    # end (the tips, or the palm) is level with its partner's.
    side_cut = f.border_side or g.border_side
    level = min(off_lo, off_hi) if side_cut else max(off_lo, off_hi)
    if level > p.max_level_lengths * length:
        return None
    return (lr - 1.0) + (wr - 1.0) + 3.0 * angle + (off_lo + off_hi) / length


def orient(
    img: np.ndarray, f: Blob, g: Blob, p: HandTipParams, prior: np.ndarray | None
) -> Pair | str:
    """The pair with its tip end decided, or the reason why it has none."""
    d = f.direction + _aligned(f, g)
    d /= np.linalg.norm(d)
    origin = 0.5 * (f.centre + g.centre)
    lo_f, hi_f, blo_f, bhi_f = _ends(f, d, origin)
    lo_g, hi_g, blo_g, bhi_g = _ends(g, d, origin)
    cut_lo, cut_hi = blo_f or blo_g, bhi_f or bhi_g
    if cut_lo and cut_hi:  # longer than the image: not the fingers (65 mm), a structure
        return "two dark bars across the whole image: not a pair of fingers"
    frame = Frame.make(origin, d)
    ta, tb = float((f.centre - origin) @ frame.e), float((g.centre - origin) @ frame.e)
    width = 0.5 * (f.width_px + g.width_px)
    lo, hi = min(lo_f, lo_g), max(hi_f, hi_g)
    # None: the image ends right beyond that end, it cannot show whether a palm is there.
    palm_lo = _palm_step(img, frame, ta, tb, width, lo, -1.0)
    palm_hi = _palm_step(img, frame, ta, tb, width, hi, +1.0)
    clear = p.palm_margin + 0.1
    ref = prior if prior is not None else np.array([0.0, 1.0])
    if cut_lo or cut_hi:
        # One end enters the image: it is the palm's unless the palm shows at the other.
        seen = palm_hi if cut_lo else palm_lo
        if seen is not None and seen > clear:
            sides = _end_sides(f, g, d, high=not cut_lo)
            return f"fingers cut by the border{named(sides)}: the finger ends are outside the image"
        tip_hi, how = cut_lo, "border"
    elif palm_lo is not None and palm_hi is not None and abs(palm_hi - palm_lo) >= p.palm_margin:
        tip_hi, how = palm_lo > palm_hi, "palm"
    elif (palm_lo is None) != (palm_hi is None):
        # One end runs up to the border: the other one decides if it clearly shows the palm,
        # else the prior (the palm, cut by the border, is as likely there as the tips).
        known = palm_hi if palm_lo is None else palm_lo
        if known is not None and known > clear:  # the palm at the known end, the tips not
            tip_hi, how = palm_hi is None, "palm"
        else:
            tip_hi, how = float(d @ ref) >= 0, "prior"
    else:
        tip_hi, how = float(d @ ref) >= 0, "prior"
    if not tip_hi:
        frame = Frame.make(origin, -d)
        ta, tb = -ta, -tb
        lo_f, hi_f, lo_g, hi_g = -hi_f, -lo_f, -hi_g, -lo_g
    # The palm end is the low one along the (possibly flipped) frame.
    palm_f, palm_g = (blo_f, blo_g) if tip_hi else (bhi_f, bhi_g)
    fa = Finger(ta, f.width_px, lo_f, hi_f, f.border_side, palm_f)
    fb = Finger(tb, g.width_px, lo_g, hi_g, g.border_side, palm_g)
    a, b = (fa, fb) if ta < tb else (fb, fa)
    step = abs((palm_hi or 0.0) - (palm_lo or 0.0)) if how == "palm" else 0.0
    return Pair(frame, a, b, how, step)


def _end_sides(f: Blob, g: Blob, d: np.ndarray, high: bool) -> tuple[str, ...]:
    """The borders touched at the ``high`` (along ``d``) or low end of the pair."""
    out: list[str] = []
    for b in (f, g):
        touching = b.border_hi if (float(b.direction @ d) >= 0) == high else b.border_lo
        if touching:
            out += [s for s in b.sides if s not in out]
    return tuple(out) or tuple(dict.fromkeys(f.sides + g.sides))


def _palm_step(
    img: np.ndarray, frame: Frame, ta: float, tb: float, width: float, s_end: float, out: float
) -> float | None:
    """Evidence of the palm beyond the finger end at ``s_end`` (``out`` = +-1 the outward
    direction): the step across the gap there over the finger contrast (about 0.4 at the
    palm, 0 at the tips); None when the image does not show both sides of that end.

    The palm's edge is where the fingers end, straight across the gap. Per profile along
    the fingers, at several places across the gap: the grey level beyond the end minus that
    inside; the palm gives the same step at every place, while a background edge that the
    gap shows at an angle (the arm behind the hand) steps a few profiles only: the median,
    weighed by the share of profiles that agree with it. And the step must lie on the
    fingers' own end (their dark-to-bright crossing, within about a pixel and a half): a
    background edge parallel to the end line (the table's far edge just beyond the tips)
    lies a few pixels off it."""
    t0, half_gap = 0.5 * (ta + tb), 0.5 * (abs(tb - ta) - width)
    ts = np.concatenate([t0 + half_gap * np.linspace(-0.6, 0.6, 7), [ta, tb]])
    k = np.arange(-1.5 * width, 1.5 * width + 1.01, 0.5)  # outward from the end, px
    prof = sample(img, frame.xy((s_end + out * k)[None, :], ts[:, None]))  # (9, K)
    gap, fingers = prof[:7], prof[7:]
    inside, beyond = k <= -0.5 * width, k >= 0.5 * width + 1.0
    ok = np.isfinite(gap).all(axis=1)
    if ok.sum() < 4 or not np.isfinite(fingers).all():
        return None
    g_in, g_out = gap[ok][:, inside].mean(axis=1), gap[ok][:, beyond].mean(axis=1)
    contrast = float(np.median(g_in)) - float(fingers[:, inside].mean())
    if contrast <= 1.0:
        return 0.0
    step = (g_out - g_in) / contrast
    med = float(np.median(step))
    same = (np.sign(step) == np.sign(med)) & (np.abs(step) >= 0.5 * abs(med))
    if abs(med) < 0.05 or not same.any():
        return abs(med) * float(np.mean(same))
    k_f = _crossing(k, fingers.mean(axis=0), inside, beyond, 0.0)
    k_g = _crossing(k, gap[ok][same].mean(axis=0), inside, beyond, k_f)
    tol = 1.5 + 0.1 * width
    on_end = float(np.exp(-(((k_g - k_f) / tol) ** 2))) if np.isfinite(k_g + k_f) else 0.0
    return abs(med) * float(np.mean(same)) * on_end


def _crossing(k: np.ndarray, v: np.ndarray, inside: np.ndarray, beyond: np.ndarray,
              near: float) -> float:  # fmt: skip
    """Where the profile ``v`` over ``k`` crosses half way between its inside and beyond
    levels, nearest ``near`` (linear interpolation); NaN if it does not."""
    thr = 0.5 * (float(v[inside].mean()) + float(v[beyond].mean()))
    above = v > thr
    idx = np.flatnonzero(above[1:] != above[:-1])
    if idx.size == 0:
        return float("nan")
    den = v[idx + 1] - v[idx]
    kc = k[idx] + (thr - v[idx]) / np.where(den != 0, den, 1.0) * (k[idx + 1] - k[idx])
    return float(kc[np.argmin(np.abs(kc - near))])
