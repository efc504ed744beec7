"""Hand-tip detector of Section 4 (Fig. 3).

1. The two fingers are the dark, elongated, parallel regions of similar length that stand
   side by side (a dark threshold, connected components and a pairing score).
2. Their boundaries are found by a Hough transform on the edges around the pair (near-
   vertical lines: the finger sides; near-horizontal: the finger ends) and refined to
   sub-pixel precision from the grey-level profile across each boundary (the 50 % point
   between the dark finger and the bright background, fitted by a line per boundary).
3. The virtual hand axis is the mean of the four side lines; the end straight line is
   fitted through the ends of both fingers; their intersection is the hand tip.
4. The result is verified, and adjusted where it disagrees, by normalised cross
   correlation with a finger-tip template; the template is drawn from the measured finger
   width, gap and direction (the fingers' well-known shape), so it fits at every distance
   and gripper opening. Its correlation score is the detection's confidence.

Every failure is an honest "not found" with the reason. Image coordinates: x right, y
down, (0, 0) the centre of the top-left pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from services.features.types import PointResult


@dataclass(frozen=True)
class HandTipParams:
    dark_level: int = 50
    """Finger pixels are darker than this (the fingers are black)."""
    min_finger_area_px: int = 40
    max_finger_area_px: int = 20000
    min_elongation: float = 2.0
    """Finger length / width."""
    max_length_ratio: float = 1.6
    max_gap_widths: float = 10.0
    """Gap between the fingers, in finger widths, at most."""
    hough_threshold: int = 12
    profile_half_px: int = 5
    ncc_search_px: int = 4
    ncc_adjust_px: float = 3.0
    """Beyond this disagreement the NCC peak replaces the line-based estimate ..."""
    ncc_min_adjust_score: float = 0.8
    """... if its score is at least this; otherwise the detection is rejected."""
    min_confidence: float = 0.3


@dataclass(frozen=True)
class Finger:
    x0: int
    y0: int
    w: int
    h: int
    area: int
    cx: float
    angle_rad: float
    """Direction of the finger's long axis from the vertical (image y), radians."""
    length: float
    width: float
    label: int


@dataclass(frozen=True)
class Line:
    """x = a * y + b (near-vertical) or y = a * x + b (near-horizontal)."""

    a: float
    b: float
    n: int


class HandTipDetector:
    """Stateless and thread-safe: ``detect(img)`` on a (H, W) uint8 image."""

    def __init__(self, params: HandTipParams | None = None) -> None:
        self.p = params or HandTipParams()

    # ------------------------------------------------------------------ 1. fingers

    def _fingers(self, img: np.ndarray) -> tuple[list[Finger], np.ndarray]:
        mask = (img < self.p.dark_level).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        out: list[Finger] = []
        for i in range(1, n):
            x, y, w, h, area = (int(v) for v in stats[i])
            if not self.p.min_finger_area_px <= area <= self.p.max_finger_area_px:
                continue
            ys, xs = np.nonzero(labels[y : y + h, x : x + w] == i)
            pts = np.column_stack([xs + x, ys + y]).astype(np.float64)
            mean = pts.mean(axis=0)
            cov = np.cov((pts - mean).T)
            evals, evecs = np.linalg.eigh(cov)
            major = evecs[:, 1]
            length = 4.0 * np.sqrt(max(evals[1], 1e-9))
            width = 4.0 * np.sqrt(max(evals[0], 1e-9))
            if length / max(width, 1e-6) < self.p.min_elongation:
                continue
            if abs(major[1]) < 0.7:  # fingers point down in the image (within ~45 deg)
                continue
            if major[1] < 0:
                major = -major
            angle = float(np.arctan2(major[0], major[1]))
            out.append(Finger(x, y, w, h, area, float(mean[0]), angle, length, width, i))
        return out, labels

    def _pair(self, fingers: list[Finger]) -> tuple[Finger, Finger] | None:
        best: tuple[float, tuple[Finger, Finger]] | None = None
        for i, f in enumerate(fingers):
            for g in fingers[i + 1 :]:
                a, b = (f, g) if f.cx < g.cx else (g, f)
                ratio = max(a.length, b.length) / min(a.length, b.length)
                if ratio > self.p.max_length_ratio:
                    continue
                if abs(a.angle_rad - b.angle_rad) > np.radians(12):
                    continue
                width = 0.5 * (a.width + b.width)
                gap = b.cx - a.cx - width
                if gap < 0.5 * width or gap > self.p.max_gap_widths * width:
                    continue
                bottom_a, bottom_b = a.y0 + a.h, b.y0 + b.h
                if abs(bottom_a - bottom_b) > 0.25 * max(a.length, b.length):
                    continue
                # Prefer equal, parallel, level fingers.
                score = (
                    (ratio - 1.0)
                    + abs(a.angle_rad - b.angle_rad) * 3
                    + abs(bottom_a - bottom_b) / max(a.length, 1.0)
                )
                if best is None or score < best[0]:
                    best = (score, (a, b))
        return None if best is None else best[1]

    # ------------------------------------------------------------------ 2. boundaries

    def _hough_sides(self, img: np.ndarray, roi: tuple[int, int, int, int]) -> int:
        """Number of near-vertical Hough lines in the ROI: the finger sides must be there."""
        x0, y0, x1, y1 = roi
        edges = cv2.Canny(img[y0:y1, x0:x1], 40, 120)
        lines = cv2.HoughLines(edges, 1, np.pi / 360, self.p.hough_threshold)
        if lines is None:
            return 0
        theta = lines[:, 0, 1]
        return int(np.sum((theta < np.radians(30)) | (theta > np.radians(150))))

    def _crossing(self, prof: np.ndarray, dark_first: bool) -> tuple[float, float] | None:
        """Sub-pixel index where ``prof`` crosses half-way between its dark and bright ends,
        and the edge's steepest step over its contrast (a blur measure)."""
        k = max(2, len(prof) // 4)
        if dark_first:
            dark, bright = float(np.median(prof[:k])), float(np.median(prof[-k:]))
        else:
            bright, dark = float(np.median(prof[:k])), float(np.median(prof[-k:]))
        if bright - dark < 25:
            return None
        t = 0.5 * (dark + bright)
        above = prof > t
        idx = np.nonzero(above[1:] != above[:-1])[0]
        if idx.size == 0:
            return None
        # The crossing nearest the middle of the window is the boundary.
        i = int(idx[np.argmin(np.abs(idx + 0.5 - (len(prof) - 1) / 2))])
        v0, v1 = float(prof[i]), float(prof[i + 1])
        steep = float(np.abs(np.diff(prof)).max()) / (bright - dark)
        return i + (t - v0) / (v1 - v0), steep

    def _side_line(
        self, img: np.ndarray, f: Finger, left_side: bool, rows: np.ndarray, steep: list[float]
    ) -> Line | None:
        """Sub-pixel line x = a*y + b of one side of finger ``f`` over ``rows``."""
        hw = self.p.profile_half_px
        xs: list[float] = []
        ys: list[float] = []
        t = np.tan(f.angle_rad)
        cy = f.y0 + f.h / 2
        for y in rows:
            xc = f.cx + t * (y - cy)
            xe = xc - f.width / 2 if left_side else xc + f.width / 2
            i0 = round(xe) - hw
            i1 = round(xe) + hw + 1
            if i0 < 0 or i1 > img.shape[1]:
                continue
            prof = img[int(y), i0:i1].astype(np.float64)
            c = self._crossing(prof, dark_first=not left_side)
            if c is not None:
                xs.append(i0 + c[0])
                ys.append(float(y))
                steep.append(c[1])
        return _fit_x_of_y(np.array(xs), np.array(ys))

    def _end_points(
        self, img: np.ndarray, f: Finger, side_l: Line, side_r: Line
    ) -> tuple[list[float], list[float]]:
        """Sub-pixel y of the finger's lower end, sampled across its inner width."""
        hw = self.p.profile_half_px + 2
        bottom = f.y0 + f.h - 1
        xs: list[float] = []
        ys: list[float] = []
        xl = side_l.a * bottom + side_l.b
        xr = side_r.a * bottom + side_r.b
        inner = np.arange(int(np.ceil(xl + 1.5)), int(np.floor(xr - 1.5)) + 1)
        for x in inner:
            j0, j1 = bottom - hw, bottom + hw + 1
            if j0 < 0 or j1 > img.shape[0]:
                continue
            prof = img[j0:j1, int(x)].astype(np.float64)
            c = self._crossing(prof, dark_first=True)
            if c is not None:
                xs.append(float(x))
                ys.append(j0 + c[0])
        return xs, ys

    # ------------------------------------------------------------------ 4. NCC

    def _template(
        self, width: float, gap: float, length: float, angle: float
    ) -> tuple[np.ndarray, tuple[float, float]]:
        """A float32 template of the finger tips and the tip's position in it."""
        ss = 4  # drawn at 4x and area-averaged: sub-pixel edges like a real sensor
        span = gap + 2 * width
        half_w = int(np.ceil(span / 2 + 2 * width + 2))
        up = int(np.ceil(min(length, 3 * width) + 2))
        down = int(np.ceil(width + 2))
        hgt, wid = up + down + 1, 2 * half_w + 1
        big = np.full((hgt * ss, wid * ss), 255, np.uint8)
        tip = (half_w * ss + (ss - 1) / 2, up * ss + (ss - 1) / 2)
        c, s = np.cos(angle), np.sin(angle)
        for sign in (-1, 1):
            off = sign * (gap / 2 + width / 2) * ss
            # finger rectangle from the tip line up to "up", centred at off across
            corners = []
            for du, dv in (
                (-width / 2 * ss, 0),
                (width / 2 * ss, 0),
                (width / 2 * ss, -up * ss * 1.5),
                (-width / 2 * ss, -up * ss * 1.5),
            ):
                u = off + du
                # rotate (u across, v along) by the finger angle
                x = tip[0] + u * c + dv * s
                y = tip[1] - u * s + dv * c
                corners.append((x, y))
            cv2.fillConvexPoly(
                big,
                np.round(np.array(corners) * 16).astype(np.int32),
                0,
                lineType=cv2.LINE_AA,
                shift=4,
            )
        small = cv2.resize(big, (wid, hgt), interpolation=cv2.INTER_AREA).astype(np.float32)
        return small, (float(half_w), float(up))

    def _ncc(
        self,
        img: np.ndarray,
        tip: tuple[float, float],
        width: float,
        gap: float,
        length: float,
        angle: float,
    ) -> tuple[float, tuple[float, float]] | None:
        tpl, (tx, ty) = self._template(width, gap, length, angle)
        r = self.p.ncc_search_px
        x0 = round(tip[0] - tx) - r
        y0 = round(tip[1] - ty) - r
        x1 = x0 + tpl.shape[1] + 2 * r
        y1 = y0 + tpl.shape[0] + 2 * r
        if x0 < 0 or y0 < 0 or x1 > img.shape[1] or y1 > img.shape[0]:
            return None
        win = img[y0:y1, x0:x1].astype(np.float32)
        res = cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED)
        _, score, _, (mx, my) = cv2.minMaxLoc(res)
        dx = _parabola(res[my, mx - 1 : mx + 2]) if 0 < mx < res.shape[1] - 1 else 0.0
        dy = _parabola(res[my - 1 : my + 2, mx]) if 0 < my < res.shape[0] - 1 else 0.0
        return float(score), (x0 + mx + dx + tx, y0 + my + dy + ty)

    # ------------------------------------------------------------------ all

    def detect(self, img: np.ndarray) -> PointResult:
        if img.ndim != 2 or img.dtype != np.uint8:
            return PointResult(
                False, reason=f"need a (H, W) uint8 image, got {img.shape} {img.dtype}"
            )
        fingers, _ = self._fingers(img)
        if len(fingers) < 2:
            return PointResult(False, reason=f"{len(fingers)} finger-like dark region(s), need two")
        pair = self._pair(fingers)
        if pair is None:
            return PointResult(False, reason="no two dark regions form a pair of fingers")
        a, b = pair
        h, w = img.shape
        if a.x0 <= 1 or b.x0 + b.w >= w - 1 or max(a.y0 + a.h, b.y0 + b.h) >= h - 2:
            return PointResult(False, reason="fingers touch the image border")
        pad = 8
        roi = (
            max(a.x0 - pad, 0),
            max(min(a.y0, b.y0) - pad, 0),
            min(b.x0 + b.w + pad, w),
            min(max(a.y0 + a.h, b.y0 + b.h) + pad, h),
        )
        if self._hough_sides(img, roi) < 2:
            return PointResult(False, reason="Hough transform found no finger boundaries")
        sides: list[Line] = []
        steep: list[float] = []
        for f in (a, b):
            # Sides are measured on the lower part of the finger (not where it meets the
            # palm, not on the tip's wedge), where they are straight.
            top = f.y0 + int(0.15 * f.h)
            bot = f.y0 + int(0.85 * f.h)
            rows = np.arange(top, max(bot, top + 3))
            for left in (True, False):
                line = self._side_line(img, f, left, rows, steep)
                if line is None or line.n < 5:
                    return PointResult(False, reason="a finger boundary could not be fitted")
                sides.append(line)
        axis = Line(
            float(np.mean([s.a for s in sides])),
            float(np.mean([s.b for s in sides])),
            sum(s.n for s in sides),
        )
        ex, ey = [], []
        for f, (sl, sr) in zip((a, b), (sides[0:2], sides[2:4]), strict=True):
            xs, ys = self._end_points(img, f, sl, sr)
            ex += xs
            ey += ys
        if len(ex) < 3:
            return PointResult(False, reason="the end line of the fingers could not be fitted")
        end = _fit_y_of_x(np.array(ex), np.array(ey))
        if end is None:
            return PointResult(False, reason="the end line of the fingers could not be fitted")
        # Intersection of x = a1*y + b1 and y = a2*x + b2.
        det = 1.0 - axis.a * end.a
        if abs(det) < 1e-6:
            return PointResult(False, reason="hand axis parallel to the end line")
        x = (axis.a * end.b + axis.b) / det
        y = end.a * x + end.b
        width = float(
            np.mean(
                [
                    sides[1].a * y + sides[1].b - (sides[0].a * y + sides[0].b),
                    sides[3].a * y + sides[3].b - (sides[2].a * y + sides[2].b),
                ]
            )
        )
        gap = float((sides[2].a * y + sides[2].b) - (sides[1].a * y + sides[1].b))
        angle = float(np.arctan(axis.a))
        ncc = self._ncc(img, (x, y), width, gap, 0.5 * (a.length + b.length), angle)
        if ncc is None:
            return PointResult(
                False, reason="finger tips too close to the image border for template verification"
            )
        score, (nx, ny) = ncc
        sharp = float(np.median(steep))
        conf = float(np.clip(score, 0.0, 1.0))
        if conf < self.p.min_confidence:
            return PointResult(False, x, y, conf, f"template match {score:.2f} too weak")
        off = float(np.hypot(nx - x, ny - y))
        if off <= self.p.ncc_adjust_px:
            return PointResult(
                True, x, y, conf, f"lines, verified by NCC ({score:.2f}, {off:.2f} px)", sharp
            )
        if score >= self.p.ncc_min_adjust_score:
            return PointResult(True, nx, ny, conf, f"adjusted by NCC by {off:.2f} px", sharp)
        return PointResult(False, x, y, conf, f"lines and template disagree by {off:.1f} px")


def _fit_x_of_y(xs: np.ndarray, ys: np.ndarray) -> Line | None:
    if xs.size < 3:
        return None
    for _ in range(2):  # one round of outlier trimming (a row crossing a notch)
        A = np.column_stack([ys, np.ones_like(ys)])
        coef, *_ = np.linalg.lstsq(A, xs, rcond=None)
        r = xs - A @ coef
        keep = np.abs(r) <= max(3.0 * float(np.median(np.abs(r))) * 1.4826, 0.3)
        if keep.all() or keep.sum() < 3:
            break
        xs, ys = xs[keep], ys[keep]
    return Line(float(coef[0]), float(coef[1]), int(xs.size))


def _fit_y_of_x(xs: np.ndarray, ys: np.ndarray) -> Line | None:
    line = _fit_x_of_y(ys, xs)
    return line


def _parabola(v: np.ndarray) -> float:
    den = v[0] - 2 * v[1] + v[2]
    return 0.0 if abs(den) < 1e-12 else float(0.5 * (v[0] - v[2]) / den)
