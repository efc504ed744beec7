"""Radial lens distortion of the stereo images, by remapping a slightly wider pinhole render.

OpenCV's model with k1 only: a point at normalised pinhole coordinates (x, y) = (X/Z, Y/Z)
appears at (x, y) (1 + k1 r^2), r^2 = x^2 + y^2, i.e. at pixel (fx x_d + cx, fy y_d + cy).
The distorted image at a pixel is therefore the pinhole image at the undistorted point of
that pixel, which is found by fixed-point iteration (to 1e-6 px in a few steps for the k1
of a real lens). Barrel distortion (k1 < 0) shows more than the pinhole's field, so the
renderer draws the pinhole image with a margin (:func:`sim_robot.scene.distortion_margin_px`)
and the maps point into it. Interpolation is bilinear on float32 images (an edge's 50 %
crossing is kept where it is). The truth cameras (:mod:`sim_robot.truth`) stay linear and
carry the coefficients, so an evaluation projects with ``cv2.projectPoints``.
"""

from __future__ import annotations

import cv2
import numpy as np


def undistort_points(xy_d: np.ndarray, k1: float, iterations: int = 8) -> np.ndarray:
    """Normalised distorted points (..., 2) -> the pinhole points they come from (..., 2)."""
    xy_d = np.asarray(xy_d, dtype=np.float64)
    xy = xy_d.copy()
    for _ in range(iterations):
        r2 = (xy * xy).sum(axis=-1, keepdims=True)
        xy = xy_d / (1.0 + k1 * r2)
    return xy


def distort_points(xy: np.ndarray, k1: float) -> np.ndarray:
    """Normalised pinhole points (..., 2) -> where the lens images them (..., 2)."""
    xy = np.asarray(xy, dtype=np.float64)
    return xy * (1.0 + k1 * (xy * xy).sum(axis=-1, keepdims=True))


class Distorter:
    """Remaps pinhole renders (with a margin) to distorted images; maps cached per optics."""

    def __init__(self) -> None:
        self._key: tuple[float, ...] | None = None
        self._maps: tuple[np.ndarray, np.ndarray] | None = None

    def maps(
        self,
        k1: float,
        intrinsics: tuple[float, float, float, float],
        size: tuple[int, int],
        margin_px: int,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(map_x, map_y), each (H, W) float32: the source pixel in the margin-extended
        pinhole render of every pixel of the distorted (W, H) image."""
        fx, fy, cx, cy = intrinsics
        w, h = size
        key = (k1, fx, fy, cx, cy, float(w), float(h), float(margin_px))
        if self._key != key or self._maps is None:
            u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
            xy_d = np.stack([(u - cx) / fx, (v - cy) / fy], axis=-1)
            xy = undistort_points(xy_d, k1)
            map_x = (xy[..., 0] * fx + cx + margin_px).astype(np.float32)
            map_y = (xy[..., 1] * fy + cy + margin_px).astype(np.float32)
            self._key, self._maps = key, (map_x, map_y)
        return self._maps

    def apply(
        self,
        img: np.ndarray,
        k1: float,
        intrinsics: tuple[float, float, float, float],
        size: tuple[int, int],
        margin_px: int,
    ) -> np.ndarray:
        """The distorted (H, W) image from the (H + 2m, W + 2m) float32 pinhole render."""
        mx, my = self.maps(k1, intrinsics, size, margin_px)
        return cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
