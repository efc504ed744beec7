"""Perturbations of rendered images a real camera and a real cell would give, each with the
transform of the true points (for rotations and crops)."""

from __future__ import annotations

import cv2
import numpy as np


def gain(img: np.ndarray, g: float) -> np.ndarray:
    """Light level: every grey level times ``g`` (saturating at 255)."""
    return np.clip(img.astype(np.float32) * g + 0.5, 0, 255).astype(np.uint8)


def low_contrast(img: np.ndarray, c: float = 0.35, mid: float = 140.0) -> np.ndarray:
    """Contrast squeezed towards ``mid`` (hazy light, a dim lens): fingers at ~93, table ~156."""
    return np.clip(mid + c * (img.astype(np.float32) - mid) + 0.5, 0, 255).astype(np.uint8)


def sensor_noise(img: np.ndarray, rng: np.random.Generator, e_per_grey: float = 58.8,
                 read_e: float = 15.0) -> np.ndarray:  # fmt: skip
    """Shot noise (Poisson in electrons) plus read noise, re-quantised to 8 bits: about 1.5
    grey levels at mid-grey, as the issue's sensor."""
    e = rng.poisson(img.astype(np.float64) * e_per_grey) + rng.normal(0.0, read_e, img.shape)
    return np.clip(e / e_per_grey + 0.5, 0, 255).astype(np.uint8)


def gaussian_noise(img: np.ndarray, rng: np.random.Generator, sigma: float) -> np.ndarray:
    return np.clip(img + rng.normal(0.0, sigma, img.shape) + 0.5, 0, 255).astype(np.uint8)


def blur(img: np.ndarray, sigma_px: float) -> np.ndarray:
    """Defocus of about ``sigma_px`` (a Gaussian of that sigma)."""
    return cv2.GaussianBlur(img, (0, 0), sigma_px)


def texture(img: np.ndarray, rng: np.random.Generator, amplitude: float = 0.25) -> np.ndarray:
    """A table texture multiplied into the whole image (wood-like grain and blotches at
    several scales, 1 +- ``amplitude``); the black fingers stay black."""
    h, w = img.shape
    field = np.zeros((h, w), np.float32)
    for cell, weight in ((4, 0.5), (12, 0.3), (40, 0.2)):
        small = rng.normal(0.0, 1.0, (h // cell + 2, w // cell + 2)).astype(np.float32)
        field += weight * cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)[:h, :w]
    grain = np.sin(np.linspace(0, 60, w, dtype=np.float32))[None, :] * 0.3
    field = ((field + grain) / float(np.abs(field + grain).max())).astype(np.float32)
    out = img.astype(np.float32) * (1.0 + amplitude * field)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def dark_distractors(img: np.ndarray, tip_px: np.ndarray, rng: np.random.Generator,
                     keep_out_px: float = 90.0) -> np.ndarray:  # fmt: skip
    """Dark clutter away from the hand: discs, a lone finger-like bar, a blotch, and a pair
    of bars too thick and too far apart to be the fingers."""
    out = img.copy()
    h, w = img.shape

    def spot() -> tuple[int, int]:
        for _ in range(200):
            c = rng.uniform([20, 20], [w - 20, h - 20])
            if np.hypot(*(c - tip_px)) > keep_out_px:
                return int(c[0]), int(c[1])
        return 20, 20

    for _ in range(3):
        cv2.circle(out, spot(), int(rng.integers(5, 14)), int(rng.integers(5, 40)), -1, cv2.LINE_AA)
    x, y = spot()
    ang = rng.uniform(0, np.pi)
    d = 30 * np.array([np.cos(ang), np.sin(ang)])
    cv2.line(out, (int(x - d[0]), int(y - d[1])), (int(x + d[0]), int(y + d[1])), 10, 9, cv2.LINE_AA)
    x, y = spot()
    cv2.ellipse(out, (x, y), (25, 12), float(rng.uniform(0, 180)), 0, 360, 30, -1, cv2.LINE_AA)
    x, y = spot()
    for dx in (-30, 30):
        cv2.rectangle(out, (x + dx - 10, y - 30), (x + dx + 10, y + 30), 15, -1, cv2.LINE_AA)
    return out


def bright_blob(img: np.ndarray, at_px: np.ndarray, radius_px: float, level: int = 255,
                elongation: float = 1.0, angle_deg: float = 0.0) -> np.ndarray:  # fmt: skip
    """A specular highlight: a bright (saturated) blob drawn with anti-aliased edges."""
    out = img.copy()
    c = (round(at_px[0] * 16), round(at_px[1] * 16))
    axes = (round(radius_px * elongation * 16), round(radius_px * 16))
    cv2.ellipse(out, c, axes, angle_deg, 0, 360, level, -1, cv2.LINE_AA, shift=4)
    return out


def rot90(img: np.ndarray, pts: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.rot90(img, k)`` (counter-clockwise) and the points (N, 2) moved with it."""
    h, w = img.shape
    p = np.atleast_2d(np.asarray(pts, float)).copy()
    out = img
    for _ in range(k % 4):
        # One counter-clockwise turn: pixel (x, y) goes to (y, W - 1 - x).
        p = np.column_stack([p[:, 1], w - 1 - p[:, 0]])
        out = np.rot90(out)
        h, w = w, h
    return np.ascontiguousarray(out), p


def rotate(img: np.ndarray, pts: np.ndarray, angle_deg: float, centre: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The image turned by ``angle_deg`` about ``centre`` (bilinear; the background that
    comes in is replicated) and the points (N, 2) moved with it."""
    M = cv2.getRotationMatrix2D((float(centre[0]), float(centre[1])), angle_deg, 1.0)
    h, w = img.shape
    out = cv2.warpAffine(img, M, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    p = np.atleast_2d(np.asarray(pts, float))
    return out, p @ M[:, :2].T + M[:, 2]


def crop(img: np.ndarray, pts: np.ndarray, x0: int, y0: int, x1: int, y1: int
         ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """``img[y0:y1, x0:x1]`` and the points (N, 2) in it."""
    return np.ascontiguousarray(img[y0:y1, x0:x1]), np.atleast_2d(pts) - np.array([x0, y0])
