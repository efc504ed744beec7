"""Overhead colour images of the real simulated scene, rendered in-process, with each object's
true centre projected (ground truth: tests only).

The realistic cell (shadows, texture, antialiasing, specular highlights; the arm's kinematic
error off: the arm stays out of the overhead view anyway). Objects keep the scene's layout or
are scattered at random places and yaws in the objects area (seeded, not overlapping, clear
of the image border), resting on the table.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from sim_robot import names as N
from sim_robot.physics import CellPhysics
from sim_robot.render import StereoRenderer
from sim_robot.scene import SceneConfig
from sim_robot.truth import camera_matrices

BOUNDING_RADIUS_M = {
    N.PEG_CYLINDER_SMALL: 0.015,
    N.PEG_CYLINDER_LARGE: 0.020,
    N.PEG_CUBOID_SQUARE: 0.0215,
    N.PEG_CUBOID_FLAT: 0.0236,
    N.OBJ_HEXAGON: 0.027,
    N.OBJ_PRISM: 0.029,
    N.OBJ_BLOCK: 0.037,
}
"""Radius of each object's footprint on the table (half its diagonal, the prism's
circumradius); the perspective of the overhead camera adds ~6 % at the image corners."""
PARK_M = (3.0, 3.0, 0.1)
"""Where an object waits out of every camera's view."""


class OverheadScene:
    """Physics and renderer of the realistic cell for overhead images."""

    def __init__(self) -> None:
        self.cfg = replace(SceneConfig.realistic(), kinematic_error_scale=0.0)
        self.ph = CellPhysics(self.cfg)
        self.r = StereoRenderer(self.ph.model, self.cfg)
        self.home = {b: self.ph.body_pose(b) for b in N.TABLE_OBJECTS}

    def close(self) -> None:
        self.r.close()

    def render(self, light_level: float = 1.0) -> np.ndarray:
        """(H, W, 3) uint8 RGB, as the image server's ColourFrame carries it."""
        self.ph.set_light_level(light_level)
        self.ph.forward()
        return self.r.render_overhead(self.ph.data)

    def true_centres_px(self, bodies: tuple[str, ...] = N.TABLE_OBJECTS) -> dict[str, np.ndarray]:
        """Body -> its centre (the body origin, mid-height) projected (2,)."""
        t = camera_matrices(self.ph.model, self.ph.data, N.CAM_OVERHEAD)
        return {b: t.image_points(self.ph.body_pose(b)[0])[0] for b in bodies}

    def reset_layout(self) -> None:
        """The scene's own layout (as the world starts)."""
        for b, (p, R) in self.home.items():
            self.ph.place_body(b, p, _quat_of(R))

    def clear_table(self) -> None:
        for b in N.TABLE_OBJECTS:
            self.ph.place_body(b, np.asarray(PARK_M), np.array([1.0, 0.0, 0.0, 0.0]))

    def scatter(self, seed: int, gap_m: float = 0.012) -> None:
        """Every object at a random place and yaw in the objects area, ``gap_m`` apart."""
        rng = np.random.default_rng(seed)
        (ax, ay), (sx, sy) = self.cfg.objects_area_centre_m, self.cfg.objects_area_size_m
        placed: list[tuple[np.ndarray, float]] = []
        order = sorted(N.TABLE_OBJECTS, key=lambda b: -BOUNDING_RADIUS_M[b])
        for b in order:
            r = BOUNDING_RADIUS_M[b]
            for _ in range(10_000):
                xy = np.array([ax + rng.uniform(-1, 1) * (sx / 2 - r - 0.01),
                               ay + rng.uniform(-1, 1) * (sy / 2 - r - 0.01)])  # fmt: skip
                if all(np.linalg.norm(xy - q) >= r + rq + gap_m for q, rq in placed):
                    break
            else:
                raise RuntimeError(f"no room for {b} (seed {seed})")
            placed.append((xy, r))
            z = float(self.home[b][0][2])
            yaw = rng.uniform(-math.pi, math.pi)
            self.ph.place_body(
                b,
                np.array([xy[0], xy[1], z]),
                np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]),
            )


def _quat_of(R: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix (3, 3) (objects at rest: yaw, or near it)."""
    w = math.sqrt(max(1.0 + R[0, 0] + R[1, 1] + R[2, 2], 1e-12)) / 2
    return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                     (R[1, 0] - R[0, 1]) / (4 * w)])  # fmt: skip
