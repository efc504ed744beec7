"""The finger boundaries of one pair: Hough lines, refined to sub-pixel lines (Section 4).

Four side lines (each finger's outer and inner side) and the end straight line through
both finger ends. Each is found by a Hough transform on the pair's Canny edges of the right
polarity near where the candidate regions put it (:mod:`.hough`), then refined: profiles
along the Hough line's normal, their 50 % crossings (:mod:`.profiles`), a robust line fit.
Lines live in the pair's frame (:class:`~.pairing.Frame`): sides ``t = a s + b``, the end
line ``s = c t + g``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.features.handtip.blobs import border_sides, named
from services.features.handtip.hough import edges, hough_line
from services.features.handtip.pairing import Finger, Pair
from services.features.handtip.params import HandTipParams
from services.features.handtip.profiles import LineFit, crossings, fit_line, steepness

SIDES = ("a_out", "a_in", "b_in", "b_out")


class NotMeasured(Exception):
    """The pair's boundaries could not be measured; the message is the reason."""


@dataclass(frozen=True)
class Boundaries:
    sides: dict[str, LineFit | None]
    """By name (``SIDES``); None where the border cuts a finger's outer side off."""
    axis: tuple[float, float]
    """The virtual hand axis t = a s + b."""
    end: LineFit
    """The end straight line s = c t + g."""
    steepness: list[float]
    """Edge sharpness of every side boundary point (pixel profiles)."""


def measure(img: np.ndarray, imgf: np.ndarray, pair: Pair, p: HandTipParams) -> Boundaries:
    """All boundaries of ``pair`` in ``img`` (H, W) uint8 (``imgf``: the same, float32)."""
    fr, w = pair.frame, pair.width
    half = p.profile_half_px or int(np.clip(round(0.55 * w), 3, 14))
    ed = edges(img, _roi(img, pair, 2.0 * w + half), p.canny_rel_high, 2.0 * p.min_contrast)
    s_e, t_e = fr.st(ed.xy)
    g_s, g_t = ed.grad @ fr.d, ed.grad @ fr.e
    steep: list[float] = []
    sides: dict[str, LineFit | None] = {}
    for name, f, sign in zip(SIDES, (pair.a, pair.a, pair.b, pair.b), (-1, 1, -1, 1), strict=True):
        sides[name] = _side(img, imgf, pair, f, sign, (s_e, t_e, g_t), half, steep, p)
    axis = hand_axis(sides)
    if axis is None:
        missing = [k for k, v in sides.items() if v is None]
        raise NotMeasured(
            f"finger boundary not found by the Hough transform ({', '.join(missing)})"
        )
    sigma = 1.0 / (2.5 * float(np.median(steep))) if steep else 1.0
    end = _end(imgf, pair, sides, (s_e, t_e, g_s), half, axis[0], sigma, p)
    return Boundaries(sides, axis, end, steep)


def _side(
    img: np.ndarray, imgf: np.ndarray, pair: Pair, f: Finger, sign: int,
    ed: tuple[np.ndarray, np.ndarray, np.ndarray], half: int, steep: list[float],
    p: HandTipParams,
) -> LineFit | None:  # fmt: skip
    """One side line of finger ``f`` (``sign`` +1: its side at larger t); ``ed`` = the edge
    pixels' s, t and gradient component along e."""
    fr = pair.frame
    s_e, t_e, g_t = ed
    length = f.s_tip - f.s_palm
    s0 = f.s_palm + p.straight_margin * length
    s1 = f.s_tip - max(p.straight_margin * length, 0.5 * pair.width + 1.0)
    if f.cut_palm and s1 - s0 < 2.0 * pair.width:
        # Little of the finger inside the border: no palm to keep away from, and all of
        # the straight side down to where the end's blur begins is needed.
        s0 = f.s_palm + 1.0
        s1 = f.s_tip - (2.5 + 0.1 * pair.width)
    if s1 - s0 < 4:
        return None
    t_exp = f.t_centre + sign * 0.5 * f.width
    # Outward (dark to bright) is +e for sign +1: the gradient points along sign * e.
    sel = (s_e >= s0) & (s_e <= s1) & (sign * g_t > 0.85)
    sel &= np.abs(t_e - t_exp) <= 0.5 * f.width + 1.5
    line = hough_line(
        s_e[sel], t_e[sel], t_exp, 0.5 * f.width + 1.5,
        np.radians(p.hough_half_angle_deg), np.radians(p.hough_angle_step_deg),
        p.hough_offset_step_px,
    )  # fmt: skip
    if line is None or line.votes < p.hough_min_votes * (s1 - s0):
        return None
    s = np.arange(np.ceil(s0), np.floor(s1) + 1.0)
    normal = sign * (fr.e * np.cos(line.phi) - fr.d * np.sin(line.phi))
    base = fr.xy(s, np.asarray(line.v(s)))
    c = crossings(imgf, base, normal, half, p.min_contrast)
    if c.ok.sum() < 5:
        return None
    pts = base[c.ok] + c.offset[c.ok, None] * normal
    ps, pt = fr.st(pts)
    fit = fit_line(ps, pt, s.size, min_points=5)
    if fit is not None:
        st = steepness(img, pts, normal, half)
        steep.extend(st[np.isfinite(st)].tolist())
    return fit


def _end(
    imgf: np.ndarray, pair: Pair, sides: dict[str, LineFit | None],
    ed: tuple[np.ndarray, np.ndarray, np.ndarray], half: int, a_axis: float, sigma: float,
    p: HandTipParams,
) -> LineFit:  # fmt: skip
    """The end straight line s = c t + g through both finger ends; ``ed`` = the edge
    pixels' s, t and gradient component along d; ``a_axis``: slope of the hand axis, to
    which the end line is about perpendicular; ``sigma``: edge blur, px."""
    fr, w = pair.frame, pair.width
    s_e, t_e, g_s = ed
    s_exp = 0.5 * (pair.a.s_tip + pair.b.s_tip)
    spans: list[tuple[float, float]] = []
    for out_k, in_k, f, sgn in (("a_out", "a_in", pair.a, -1), ("b_out", "b_in", pair.b, 1)):
        t_in, t_out = _t_at(sides[in_k], s_exp), _t_at(sides[out_k], s_exp)
        if t_in is None:
            raise NotMeasured("a finger's inner boundary is missing")
        if t_out is None:  # cut lengthwise: as wide as the other, the image crops it
            other = pair.b if f is pair.a else pair.a
            t_out = t_in + sgn * max(other.width, f.width)
        spans.append((min(t_in, t_out), max(t_in, t_out)))
    window = 0.5 * w + 3.0
    sel = (np.abs(s_e - s_exp) <= window) & (g_s > 0.85)
    sel &= ((t_e >= spans[0][0] + 1) & (t_e <= spans[0][1] - 1)) | (
        (t_e >= spans[1][0] + 1) & (t_e <= spans[1][1] - 1)
    )
    line = hough_line(
        t_e[sel], s_e[sel], s_exp, window, np.radians(p.hough_half_angle_deg),
        np.radians(p.hough_angle_step_deg), p.hough_offset_step_px,
        phi_centre_rad=float(np.arctan(-a_axis)),
    )  # fmt: skip
    need = p.hough_min_votes * sum(max(hi - lo - 2.0, 0.0) for lo, hi in spans)
    if line is None or line.votes < need:
        raise NotMeasured("the end line of the fingers was not found by the Hough transform")
    normal = fr.d * np.cos(line.phi) - fr.e * np.sin(line.phi)
    # Away from the corners, where the side boundaries' blur reaches the end's profiles.
    margin = 1.5 + max(0.0, sigma - 0.5)
    ts_all, ss_all = [], []
    tried = 0
    cuts = (sides["a_out"] is None, sides["b_out"] is None)
    for (lo, hi), cut in zip(spans, cuts, strict=True):
        t = np.arange(np.ceil(lo + margin), np.floor(hi - margin) + 1.0)
        if t.size == 0:
            raise NotMeasured("a finger end is too narrow to measure")
        base = fr.xy(np.asarray(line.v(t)), t)
        inside = ~outside(imgf, base, 0.0)
        if cut and inside.any():  # a finger cut lengthwise: its visible part
            base, t = base[inside], t[inside]
        c = crossings(imgf, base, normal, half + 2, p.min_contrast, max(2.0, 2.5 * sigma))
        if c.ok.sum() < (1 if cut else 2):
            out = outside(imgf, base, half + 2)
            if out.any():
                where = named(border_sides(base[out], imgf.shape, half + 2))
                raise NotMeasured(
                    f"fingers cut by the border{where}: the finger ends are outside the image"
                )
            raise NotMeasured("a finger end could not be measured")
        tried += t.size
        ps, pt = fr.st(base[c.ok] + c.offset[c.ok, None] * normal)
        ts_all.append(pt)
        ss_all.append(ps)
    fit = fit_line(np.concatenate(ts_all), np.concatenate(ss_all), tried, min_points=4)
    if fit is None:
        raise NotMeasured("the end line of the fingers could not be fitted")
    return fit


def hand_axis(sides: dict[str, LineFit | None]) -> tuple[float, float] | None:
    """The virtual hand axis (a, b): the mean of the four side lines, or of the inner pair
    alone when the border cuts an outer side off (each finger's outline is symmetric about
    its middle from any viewpoint, so the inner pair gives the axis too)."""
    a_in, b_in = sides["a_in"], sides["b_in"]
    if a_in is None or b_in is None:
        return None
    lines = [a_in, b_in]
    a_out, b_out = sides["a_out"], sides["b_out"]
    if a_out is not None and b_out is not None:
        lines += [a_out, b_out]
    return float(np.mean([f.a for f in lines])), float(np.mean([f.b for f in lines]))


def _t_at(fit: LineFit | None, s: float) -> float | None:
    return None if fit is None else float(fit.at(s))


def width_at(sides: dict[str, LineFit | None], s: float, default: float) -> float:
    """Mean finger width at ``s`` over the fingers with both sides."""
    ws = []
    for out_k, in_k in (("a_out", "a_in"), ("b_out", "b_in")):
        o, i = _t_at(sides[out_k], s), _t_at(sides[in_k], s)
        if o is not None and i is not None:
            ws.append(abs(i - o))
    return float(np.mean(ws)) if ws else default


def gap_at(sides: dict[str, LineFit | None], s: float, default: float) -> float:
    """Gap between the inner sides at ``s``."""
    ai, bi = _t_at(sides["a_in"], s), _t_at(sides["b_in"], s)
    return default if ai is None or bi is None else bi - ai


def _roi(img: np.ndarray, pair: Pair, pad: float) -> tuple[int, int, int, int]:
    fr, a, b = pair.frame, pair.a, pair.b
    s = np.array([a.s_palm, a.s_tip, b.s_palm, b.s_tip])
    t = np.array([a.t_centre - a.width, a.t_centre + a.width,
                  b.t_centre - b.width, b.t_centre + b.width])  # fmt: skip
    lo_s, hi_s, lo_t, hi_t = s.min() - pad, s.max() + pad, t.min() - pad, t.max() + pad
    corners = fr.xy(np.array([lo_s, lo_s, hi_s, hi_s]), np.array([lo_t, hi_t, lo_t, hi_t]))
    h, w = img.shape
    x0, y0 = np.floor(corners.min(axis=0)).astype(int)
    x1, y1 = np.ceil(corners.max(axis=0)).astype(int) + 1
    return max(int(x0), 0), max(int(y0), 0), min(int(x1), w), min(int(y1), h)


def outside(img: np.ndarray, pts: np.ndarray, margin: float) -> np.ndarray:
    """(N,) whether points (N, 2) lie within ``margin`` px of the image border or beyond."""
    h, w = img.shape
    x, y = pts[:, 0], pts[:, 1]
    return np.asarray((x < margin) | (y < margin) | (x > w - 1 - margin) | (y > h - 1 - margin))
