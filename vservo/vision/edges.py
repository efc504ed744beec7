"""Edge points of a monochrome image by thresholded gradient magnitudes (paper Section 8,
Fig. 9(b)), thinned and located to a fraction of a pixel.

The paper binarises the gradient magnitude; a binary edge band several pixels wide would
put every ellipse fitted to it at the band's middle, which a shading gradient across the
band moves by tenths of a pixel. So the band is thinned to the ridge of the magnitude
along the gradient (non-maximum suppression) and each ridge point is moved to the peak of
a parabola through the magnitudes at -1, 0, +1 px along the gradient: on a blurred step
edge the peak is the edge to ~0.05 px.

Pixel centres are at integer coordinates (x right, y down), as everywhere in vservo.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from vservo.vision.errors import VisionError
from vservo.vs.arrays import FloatArray

__all__ = ["EdgeParams", "EdgePoints", "edge_points"]


@dataclass(frozen=True)
class EdgeParams:
    """How edges are told from texture and noise."""

    blur_sigma_px: float = 1.0
    """Gaussian pre-smoothing: the sensor noise (sigma 0.5 grey) would otherwise make the
    3 x 3 Sobel's magnitude ridge wander by tenths of a pixel."""
    min_magnitude: float = 6.0
    """Absolute floor of the threshold (grey levels per pixel): the table's grain and the
    noise stay below it at every light level of the cell (50-150 %)."""
    relative_threshold: float = 0.25
    """The threshold is at least this fraction of the window's 99th-percentile magnitude:
    what counts as an edge follows the light level and the contrast of the scene."""


@dataclass(frozen=True)
class EdgePoints:
    """Thinned edge points of one window, image coordinates."""

    xy_px: FloatArray
    """(N, 2) sub-pixel positions."""
    normal: FloatArray
    """(N, 2) unit gradient directions (towards the brighter side)."""
    magnitude: FloatArray
    """(N,) gradient magnitude at the ridge (grey levels per pixel)."""
    threshold: float
    """The magnitude threshold the window was binarised at."""

    def __len__(self) -> int:
        return int(self.xy_px.shape[0])

    def subset(self, keep: npt.NDArray[np.bool_]) -> EdgePoints:
        return EdgePoints(self.xy_px[keep], self.normal[keep], self.magnitude[keep],
                          self.threshold)  # fmt: skip


def _gradients(gray: npt.NDArray[np.float32], sigma: float) -> tuple[np.ndarray, np.ndarray]:
    g = cv2.GaussianBlur(gray, (0, 0), sigma) if sigma > 0 else gray
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    return gx, gy


def edge_points(
    gray: npt.ArrayLike,
    window: tuple[int, int, int, int] | None = None,
    params: EdgeParams = EdgeParams(),
) -> EdgePoints:
    """Edge points of ``gray`` (H, W) inside ``window`` (x0, y0, x1, y1), exclusive ends;
    the whole image when None. The window is cut with a margin, so points near its border
    are as good as those inside it. :class:`VisionError` for an empty window."""
    img = np.asarray(gray)
    if img.ndim != 2:
        raise VisionError(f"edge_points needs a monochrome (H, W) image, got shape {img.shape}")
    h, w = img.shape
    x0, y0, x1, y1 = (0, 0, w, h) if window is None else window
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    if x1 - x0 < 3 or y1 - y0 < 3:
        raise VisionError(f"edge window {window} is empty in a {w} x {h} image")
    m = int(np.ceil(3 * params.blur_sigma_px)) + 2
    ox, oy = max(0, x0 - m), max(0, y0 - m)
    crop = img[oy : min(h, y1 + m), ox : min(w, x1 + m)].astype(np.float32)
    gx, gy = _gradients(crop, params.blur_sigma_px)
    mag = np.hypot(gx, gy)
    inner = mag[y0 - oy : y1 - oy, x0 - ox : x1 - ox]
    thr = max(params.min_magnitude, params.relative_threshold * float(np.percentile(inner, 99)))
    # ridge along the gradient: compare with the magnitude one pixel either way, bilinear
    H, W = mag.shape
    ys, xs = np.nonzero(mag > thr)
    keep = (xs >= x0 - ox) & (xs < x1 - ox) & (ys >= y0 - oy) & (ys < y1 - oy)
    keep &= (xs >= 1) & (xs < W - 1) & (ys >= 1) & (ys < H - 1)
    xs, ys = xs[keep], ys[keep]
    m0 = mag[ys, xs]
    nx, ny = gx[ys, xs] / m0, gy[ys, xs] / m0
    mp = _bilinear(mag, xs + nx, ys + ny)
    mn = _bilinear(mag, xs - nx, ys - ny)
    ridge = (m0 >= mp) & (m0 > mn)
    xs, ys, m0, nx, ny, mp, mn = (a[ridge] for a in (xs, ys, m0, nx, ny, mp, mn))
    denom = mp - 2.0 * m0 + mn
    t = np.where(denom < 0.0, 0.5 * (mn - mp) / np.where(denom < 0.0, denom, -1.0), 0.0)
    t = np.clip(t, -0.5, 0.5)
    xy = np.column_stack([xs + t * nx + ox, ys + t * ny + oy]).astype(np.float64)
    normal = np.column_stack([nx, ny]).astype(np.float64)
    return EdgePoints(xy, normal, m0.astype(np.float64), thr)


def _bilinear(a: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``a`` sampled at (x, y) (N,), clamped inside."""
    H, W = a.shape
    x = np.clip(x, 0.0, W - 1.001)
    y = np.clip(y, 0.0, H - 1.001)
    xi, yi = np.floor(x).astype(np.intp), np.floor(y).astype(np.intp)
    fx, fy = x - xi, y - yi
    return (a[yi, xi] * (1 - fx) * (1 - fy) + a[yi, xi + 1] * fx * (1 - fy)
            + a[yi + 1, xi] * (1 - fx) * fy + a[yi + 1, xi + 1] * fx * fy)  # fmt: skip
