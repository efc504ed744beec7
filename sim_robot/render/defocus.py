"""Thin-lens defocus from the depth buffer and the focus setting.

An object at depth D, with the lens focused at S, focal length f and aperture diameter
A = f / N is imaged as a blur disc of diameter ``c = A f |D - S| / (D (S - f))`` on the
sensor, ``c / pixel_pitch`` in pixels. The disc is replaced by the Gaussian of equal second
moment, sigma = c / 4. The reversed-Z depth buffer value z is affine in 1/D, so sigma is an
affine function of z followed by abs(): no per-pixel division. Before that the depth buffer is
max-filtered (nearest surface in a 5x5 window) so that a sharp object in front of a blurred
background keeps a sharp silhouette and a blurred foreground bleeds over its edge, as with a
real lens (a plain per-pixel blur smears the in-focus fingers into the out-of-focus background
and biases focus measures). The image is blurred at a few quantised sigma levels (0, 0.5, 1,
1.5, 2, 3, 4, 6, 8 px), only up to the largest sigma present, and each pixel interpolates
between its two neighbouring levels with weights linear in variance (sigma^2): exact in the
variance sense, and the blur is a continuous, monotone function of |D - S| (focus servoing
sees a smooth response).
"""

from __future__ import annotations

import cv2
import numpy as np

SIGMA_LEVELS_PX: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)
"""Quantised Gaussian blur levels (pixels); blur beyond the last level is clamped."""
DEPTH_DILATE_PX = 5
"""Window (pixels) of the nearest-surface filter applied to the depth before defocus."""

_KERNEL = np.ones((DEPTH_DILATE_PX, DEPTH_DILATE_PX), np.uint8)


def blur_sigma_px(
    depth_m: np.ndarray, focus_m: float, focal_m: float, pitch_m: float, f_number: float
) -> np.ndarray:
    """Gaussian blur sigma (pixels) of the thin-lens model for depths (metres), any shape."""
    s = max(float(focus_m), 1.001 * focal_m)
    aperture = focal_m / float(f_number)
    d = np.asarray(depth_m, dtype=float)
    coc = aperture * focal_m * np.abs(d - s) / (d * (s - focal_m))
    return 0.25 * coc / pitch_m  # type: ignore[no-any-return]


def defocus(
    img: np.ndarray,
    zb: np.ndarray,
    focus_m: float,
    focal_m: float,
    pitch_m: float,
    f_number: float,
    near_far: tuple[float, float],
) -> np.ndarray:
    """The image (H, W) float32 blurred per pixel by the depth (reversed-Z buffer ``zb``)."""
    s = max(focus_m, 1.001 * focal_m)
    aperture = focal_m / float(f_number)
    # sigma = k |1 - S/D| with k = A f / ((S - f) pitch) / 4 and 1/D = a z + b.
    k = 0.25 * aperture * focal_m / ((s - focal_m) * pitch_m)
    near, far = near_far
    a = 1.0 / near - 1.0 / far
    b = 1.0 / far
    znear = cv2.dilate(zb, _KERNEL)  # nearest surface (reversed Z: max)
    var = znear * np.float32(-k * s * a) + np.float32(k * (1.0 - s * b))
    np.multiply(var, var, out=var)  # sigma^2 (abs not needed)
    vmax = float(var.max())
    out = img.copy()
    prev = img
    levels = SIGMA_LEVELS_PX
    for i in range(1, len(levels)):
        v0 = levels[i - 1] ** 2
        if v0 >= vmax:
            break
        v1 = levels[i] ** 2
        blurred = cv2.GaussianBlur(img, (0, 0), levels[i])
        w = (var - np.float32(v0)) * np.float32(1.0 / (v1 - v0))
        np.clip(w, 0.0, 1.0, out=w)
        out += w * (blurred - prev)
        prev = blurred
    return out
