"""Derived geometry of the cell: the head point, the working-space corners, the nominal head.

World frame = arm base frame (origin at the arm base, Z up, metres). The stereo head stands
``head_distance_m`` from the working-space centre, ``head_elevation_deg`` above horizontal,
at ``ws_centre + d * (cos e, 0, sin e)``: it looks along -X, slightly down, at the arm from
the front.
"""

from __future__ import annotations

import math

import numpy as np

from sim_robot.scene.config import SceneConfig


def head_position(cfg: SceneConfig) -> np.ndarray:
    """Head point (intersection of pan and tilt axes, midpoint of the baseline), base frame."""
    e = math.radians(cfg.head_elevation_deg)
    c = np.asarray(cfg.ws_centre_base_m, dtype=float)
    return c + cfg.head_distance_m * np.array([math.cos(e), 0.0, math.sin(e)])


def ws_corners(cfg: SceneConfig) -> np.ndarray:
    """The 8 corners of the working-space box, (8, 3), base frame."""
    c = np.asarray(cfg.ws_centre_base_m, dtype=float)
    h = 0.5 * np.asarray(cfg.ws_size_m, dtype=float)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return c + signs * h


def nominal_head(cfg: SceneConfig) -> tuple[float, float, float]:
    """(pan, tilt, vergence) in rad that point BOTH optical axes through the ws centre.

    Signs: pan > 0 turns the head about world +Z (towards -Y), tilt > 0 looks down,
    vergence > 0 turns both cameras inward by the same angle. Exact (closed form) because the
    camera centres lie on the tilt and vergence axes: pan aims the head point at the centre,
    tilt equals the elevation of the centre seen from the head point, and each camera turns
    inward by asin((b/2) / |centre - camera|) (both camera centres and the ws centre then lie
    in the tilted bar plane).
    """
    h = head_position(cfg)
    w = np.asarray(cfg.ws_centre_base_m, dtype=float)
    d = w - h  # from head point to ws centre
    # Looking direction at pan psi (home -X): (-cos psi, -sin psi, 0)
    pan = math.atan2(-d[1], -d[0])
    horiz = math.hypot(d[0], d[1])
    tilt = math.atan2(-d[2], horiz)
    dist = float(np.linalg.norm(d))
    half_b = 0.5 * cfg.baseline_m
    vergence = math.atan2(half_b, dist)  # = asin(b/2 / sqrt(dist^2 + (b/2)^2))
    return pan, tilt, vergence


def fmt(*xs: float) -> str:
    """Numbers for MJCF attributes (9 significant digits)."""
    return " ".join(f"{x:.9g}" for x in xs)
