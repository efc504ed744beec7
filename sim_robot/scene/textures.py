"""Procedural textures of the realistic cell: a grained table top and a plaster back wall.

Generated from a fixed seed (the same images in every process) as PNG bytes that
:func:`~sim_robot.scene.load_model` hands to MuJoCo as in-memory assets: nothing is written
to disk. Both are sums of Gaussian-filtered noise at a few scales (blotches of a few
centimetres, a millimetre grain, fibres along one direction, sparse dark specks), so edges
of every orientation and contrast appear behind the fingers, as on a real bench.

Scale: the table texture repeats every 0.5 m (512 texels: ~1 mm per texel, about one image
pixel at the working-space distance); the wall texture every 1 m.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

TEXTURE_PX = 512
TABLE_REPEAT_PER_M = 2.0
WALL_REPEAT_PER_M = 1.0
TABLE_TEXTURE = "table.png"
WALL_TEXTURE = "wall.png"
TABLE_MEAN_GREY = 204.0
"""The untextured table's albedo (0.80) in grey levels: the textured one is as light on
average."""
WALL_MEAN_GREY = 190.0


def _noise(rng: np.random.Generator, sigma_px: tuple[float, float], amp: float) -> np.ndarray:
    """White noise filtered by a Gaussian of ``sigma_px`` (x, y) in the frequency domain
    (so the texture tiles seamlessly), scaled to standard deviation ``amp``; (N, N)."""
    n = rng.standard_normal((TEXTURE_PX, TEXTURE_PX))
    fy = np.fft.fftfreq(TEXTURE_PX)[:, None]
    fx = np.fft.rfftfreq(TEXTURE_PX)[None, :]
    sx, sy = sigma_px
    gain = np.exp(-2.0 * np.pi**2 * ((sx * fx) ** 2 + (sy * fy) ** 2))
    out = np.fft.irfft2(np.fft.rfft2(n) * gain, s=n.shape)
    s = float(out.std())
    return (out * (amp / s) if s > 0 else out).astype(np.float32)


def _png(grey: np.ndarray) -> bytes:
    img = np.clip(grey + 0.5, 0, 255).astype(np.uint8)
    rgb = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    ok, buf = cv2.imencode(".png", rgb)
    if not ok:
        raise RuntimeError("could not encode a texture as PNG")
    return bytes(buf.tobytes())


@functools.cache
def table_png(contrast: float = 1.0) -> bytes:
    """The table top: light laminate with blotches, grain, fibres and specks; ``contrast``
    scales every deviation from the mean grey."""
    rng = np.random.default_rng(20240917)
    g = np.full((TEXTURE_PX, TEXTURE_PX), TABLE_MEAN_GREY, np.float32)
    g += _noise(rng, (30.0, 30.0), 9.0)  # blotches (~3 cm)
    g += _noise(rng, (4.0, 4.0), 5.0)
    g += _noise(rng, (0.7, 0.7), 4.0)  # grain at the pixel scale
    g += _noise(rng, (0.8, 18.0), 6.0)  # fibres along the texture's v
    specks = rng.random((TEXTURE_PX, TEXTURE_PX)) < 0.0015
    g[specks] -= 60.0
    return _png(TABLE_MEAN_GREY + np.float32(contrast) * (g - TABLE_MEAN_GREY))


@functools.cache
def wall_png() -> bytes:
    """The back wall: plaster with soft blotches and a fine grain."""
    rng = np.random.default_rng(20240918)
    g = np.full((TEXTURE_PX, TEXTURE_PX), WALL_MEAN_GREY, np.float32)
    g += _noise(rng, (40.0, 40.0), 10.0)
    g += _noise(rng, (2.0, 2.0), 4.0)
    g += _noise(rng, (0.6, 0.6), 3.0)
    return _png(g)


def texture_assets(table_contrast: float = 1.0) -> dict[str, bytes]:
    """File name -> PNG bytes of every texture the scene refers to."""
    return {TABLE_TEXTURE: table_png(table_contrast), WALL_TEXTURE: wall_png()}
