"""Edges and the Hough transform that extracts the finger boundaries (Section 4).

Edges: Canny on a region around the finger pair, with thresholds relative to that region's
gradient distribution (the finger boundaries are its strongest edges at any light level).
Each edge pixel keeps its gradient, so a boundary's Hough accumulates only pixels of its
polarity (dark finger on the correct side) and direction.

The Hough transform is taken in the pair's frame, for lines close to a known direction:
a line ``v = b + u tan(phi)`` (u along the expected direction, v across) gets the votes of
the edge pixels with ``b = v - u tan(phi)``, for phi in a window of a few degrees. The
strongest cell is the boundary line.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Edges:
    """Canny edge pixels of a region: image coordinates (N, 2) and unit gradients (N, 2)
    pointing from dark to bright."""

    xy: np.ndarray
    grad: np.ndarray
    high: float
    """Canny's high threshold used (gradient magnitude, L2 of 3x3 Sobel)."""


def edges(img: np.ndarray, roi: tuple[int, int, int, int], rel_high: float, floor: float) -> Edges:
    """Canny edges of ``img[y0:y1, x0:x1]`` (roi = x0, y0, x1, y1) with relative thresholds:
    high = ``rel_high`` x the region's 99.5 % gradient magnitude (at least ``floor``)."""
    x0, y0, x1, y1 = roi
    win = np.ascontiguousarray(img[y0:y1, x0:x1])
    dx = cv2.Sobel(win, cv2.CV_16S, 1, 0, ksize=3)
    dy = cv2.Sobel(win, cv2.CV_16S, 0, 1, ksize=3)
    mag = np.hypot(dx.astype(np.float32), dy.astype(np.float32))
    high = max(rel_high * float(np.percentile(mag, 99.5)), floor)
    e = cv2.Canny(dx, dy, 0.4 * high, high, L2gradient=True)
    ys, xs = np.nonzero(e)
    g = np.column_stack([dx[ys, xs], dy[ys, xs]]).astype(np.float64)
    g /= np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-9)
    return Edges(np.column_stack([xs + x0, ys + y0]).astype(np.float64), g, high)


@dataclass(frozen=True)
class HoughLine:
    """v = b + u tan(phi) in the (u, v) coordinates it was found in."""

    phi: float
    b: float
    votes: float

    def v(self, u: float | np.ndarray) -> float | np.ndarray:
        return self.b + np.tan(self.phi) * u


def hough_line(
    u: np.ndarray,
    v: np.ndarray,
    b_expected: float,
    b_window: float,
    half_angle_rad: float,
    angle_step_rad: float,
    offset_step_px: float,
    phi_centre_rad: float = 0.0,
) -> HoughLine | None:
    """The line v = b + u tan(phi) through points (u, v) (one vote each), with
    |phi - phi_centre| <= half_angle and |b - b_expected| <= b_window: of the cells with at
    least 3/4 of the most votes, the one nearest the expected offset (a parallel edge of the
    background beside a boundary can collect as many votes). None without points."""
    if u.size == 0:
        return None
    phis = phi_centre_rad + np.arange(
        -half_angle_rad, half_angle_rad + 0.5 * angle_step_rad, angle_step_rad
    )
    b = v[None, :] - u[None, :] * np.tan(phis)[:, None]  # (n_phi, n_pts)
    lo = b_expected - b_window
    nb = int(np.ceil(2 * b_window / offset_step_px)) + 1
    bi = np.floor((b - lo) / offset_step_px).astype(np.int64)
    valid = (bi >= 0) & (bi < nb)
    if not valid.any():
        return None
    pi = np.broadcast_to(np.arange(phis.size)[:, None], b.shape)
    acc = np.bincount((pi * nb + bi)[valid], minlength=phis.size * nb).astype(np.float64)
    acc = acc.reshape(phis.size, nb)
    # A line between two cells splits its votes (and pixel staircases spread them): score a
    # cell with its neighbours.
    sm = acc.copy()
    sm[:, :-1] += acc[:, 1:]
    sm[:, 1:] += acc[:, :-1]
    sm2 = sm.copy()
    sm2[:-1] += 0.5 * sm[1:]
    sm2[1:] += 0.5 * sm[:-1]
    best = float(sm2.max())
    cells = np.argwhere(sm2 >= 0.75 * best)
    b_cells = lo + (cells[:, 1] + 0.5) * offset_step_px
    cost = np.abs(b_cells - b_expected) + 0.1 * np.abs(phis[cells[:, 0]] - phi_centre_rad) / max(
        angle_step_rad, 1e-9
    ) * offset_step_px
    ip, ib = cells[int(np.argmin(cost))]
    return HoughLine(float(phis[ip]), lo + (ib + 0.5) * offset_step_px, float(acc[ip, ib]
                     + (acc[ip, ib + 1] if ib + 1 < nb else 0.0)
                     + (acc[ip, ib - 1] if ib > 0 else 0.0)))
