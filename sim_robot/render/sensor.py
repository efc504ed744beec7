"""The camera's sensor: noise (Gaussian in grey levels, or shot + read noise in electrons)
and 8-bit quantisation.

Random numbers come from OpenCV's generator seeded from a caller-provided
``numpy.random.Generator`` (reproducible, and ~4x cheaper than numpy's normals for 300k
pixels).
"""

from __future__ import annotations

import cv2
import numpy as np

from sim_robot.scene import SensorModel


class SensorNoise:
    """Adds noise to float32 images in place, reusing one noise buffer per image shape."""

    def __init__(self) -> None:
        self._noise = np.empty((1, 1), np.float32)

    def _normals(self, shape: tuple[int, ...], rng: np.random.Generator | None) -> np.ndarray:
        if self._noise.shape != shape:
            self._noise = np.empty(shape, np.float32)
        gen = rng if rng is not None else np.random.default_rng()
        cv2.setRNGSeed(int(gen.integers(0, 2**31 - 1)))
        cv2.randn(self._noise, np.zeros(1), np.ones(1))
        return self._noise

    def gaussian(self, img: np.ndarray, sigma: float, rng: np.random.Generator | None) -> None:
        """Additive Gaussian noise of ``sigma`` grey levels (the idealised cell's sensor)."""
        n = self._normals(img.shape, rng)
        img += n * np.float32(sigma)

    def electrons(
        self, img: np.ndarray, model: SensorModel, rng: np.random.Generator | None
    ) -> None:
        """Shot noise (Poisson in electrons, as a Gaussian of equal variance) plus read noise,
        after clipping at the full well: sigma = sqrt(e + read^2) / gain grey levels."""
        np.clip(img, 0.0, 255.0, out=img)
        g = model.gain_e_per_grey
        sigma = img * np.float32(1.0 / g) + np.float32((model.read_noise_e / g) ** 2)
        np.sqrt(sigma, out=sigma)
        n = self._normals(img.shape, rng)
        img += n * sigma


def quantise(img: np.ndarray) -> np.ndarray:
    """Round to the nearest of 256 grey levels, clipped: (H, W) float32 -> uint8."""
    img += np.float32(0.5)
    np.clip(img, 0.0, 255.0, out=img)
    return img.astype(np.uint8)
