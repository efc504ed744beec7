"""The light spot composited into a monochrome render with its exact pixel coverage.

OpenGL samples each pixel at its centre (or at a few MSAA samples), so a small blob rendered
by OpenGL has a quantised edge and its centroid carries an error of up to ~0.3 px. The light
spot is the goal point of the servoing experiments, so in the monochrome images it is NOT
drawn by OpenGL (its geom group is hidden) but composited here with its exact pixel-area
coverage (8 x 8 ray-sphere samples per pixel, occlusion from the depth buffer), like a real
sensor integrating over each pixel: saturated white (255) where fully covered, partial values
on the rim. An intensity-weighted centroid of the spot above the local background then
matches the true projection to ~0.01 px. It is an LED: the light level does not dim it.
"""

from __future__ import annotations

import mujoco
import numpy as np

SPOT_SUBSAMPLES = 8
"""Ray samples per pixel and axis for the light-spot coverage."""
SPOT_GREY = 255.0
"""Grey level of a pixel fully covered by the light spot (saturated, like a bright LED)."""

_SUB = (np.arange(SPOT_SUBSAMPLES, dtype=float) + 0.5) / SPOT_SUBSAMPLES - 0.5


def composite_spot(
    img: np.ndarray,
    zb: np.ndarray,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    cam_id: int,
    spot_geom: int,
    intrinsics: tuple[float, float, float, float],
    near_far: tuple[float, float],
) -> None:
    """Paint the light spot into ``img`` (H, W) float32, in place, with exact coverage.

    ``zb`` (H, W) is the reversed-Z depth buffer of the same render (the spot's own depth is
    written where it covers more than half a pixel, so that defocus treats it as the nearest
    surface there); ``intrinsics`` = (fx, fy, cx, cy) of the rendered image in pixels.
    """
    h, w = img.shape
    fx, fy, cx, cy = intrinsics
    R_mj = np.asarray(data.cam_xmat[cam_id], dtype=float).reshape(3, 3)
    rel = np.asarray(data.geom_xpos[spot_geom], dtype=float) - data.cam_xpos[cam_id]
    s = R_mj.T @ rel
    s = np.array([s[0], -s[1], -s[2]])  # OpenCV camera frame (x right, y down, z fwd)
    radius = float(model.geom_size[spot_geom][0])
    if s[2] <= radius:
        return
    u0 = fx * s[0] / s[2] + cx
    v0 = fy * s[1] / s[2] + cy
    r_px = max(fx, fy) * radius / (s[2] - radius) + 2.0
    x0, x1 = int(np.floor(u0 - r_px)), int(np.ceil(u0 + r_px)) + 1
    y0, y1 = int(np.floor(v0 - r_px)), int(np.ceil(v0 + r_px)) + 1
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, w), min(y1, h)
    if x0 >= x1 or y0 >= y1:
        return
    # sub-pixel ray samples: (ny, nx, k, k)
    us = np.arange(x0, x1, dtype=float)[:, None] + _SUB[None, :]
    vs = np.arange(y0, y1, dtype=float)[:, None] + _SUB[None, :]
    dx = ((us - cx) / fx)[None, :, None, :]  # (1, nx, 1, k)
    dy = ((vs - cy) / fy)[:, None, :, None]  # (ny, 1, k, 1)
    # distance^2 of the sphere centre from the ray through (dx, dy, 1)
    dot = s[0] * dx + s[1] * dy + s[2]
    n2 = dx * dx + dy * dy + 1.0
    dist2 = float(s @ s) - dot * dot / n2
    hit = (dist2 < radius * radius) & (dot > 0.0)
    cov = hit.mean(axis=(2, 3))  # (ny, nx)
    if not cov.any():
        return
    # occlusion by the scene (depth buffer has no spot): compare z-depths
    near, far = near_far
    z_front = s[2] - radius
    zwin = zb[y0:y1, x0:x1]
    scene_d = far * near / (zwin.astype(np.float64) * (far - near) + near)
    cov = np.where(scene_d > z_front, cov, 0.0).astype(np.float32)
    win = img[y0:y1, x0:x1]
    win += cov * (np.float32(SPOT_GREY) - win)
    # the spot's own depth drives the defocus of the pixels it covers
    z_spot = np.float32((far * near / s[2] - near) / (far - near))
    zwin[cov > 0.5] = z_spot
