"""Synthetic pinhole cameras K [R | t] around the paper's working space (Section 10).

A 0.2 x 0.4 x 0.2 m working space whose centre is 1.4 m from the camera, f = 1236 px,
640 x 480 images.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

F_PX = 1236.0

WIDTH, HEIGHT = 640, 480

CENTRE = np.array([0.6, 0.0, 0.3])

EXTENT = np.array([0.2, 0.4, 0.2])

# Repeatable in CI: no example database, derandomised search.
PROPS = settings(derandomize=True, database=None, deadline=None, max_examples=40)


def rot_axis(axis: Sequence[float] | np.ndarray, deg: float) -> np.ndarray:
    a = np.radians(deg)
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * Kx + (1 - np.cos(a)) * Kx @ Kx


def look_at(C: np.ndarray, target: np.ndarray, roll_deg: float = 0.0) -> np.ndarray:
    """Rotation base -> camera with camera z towards ``target``, image y down."""
    z = target - C
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.vstack([x, y, z])
    return rot_axis([0, 0, 1], roll_deg) @ R


def intrinsics(f: float = F_PX, cx: float = 325.0, cy: float = 236.0, skew: float = 0.0):
    return np.array([[f, skew, cx], [0.0, f * 1.01, cy], [0.0, 0.0, 1.0]])


def camera(K: np.ndarray, R: np.ndarray, C: np.ndarray) -> np.ndarray:
    return K @ np.hstack([R, (-R @ C)[:, None]])


def paper_camera(offset=(1.4, -0.15, 0.05), roll_deg: float = 0.0):
    C = CENTRE + np.asarray(offset, float)
    K = intrinsics()
    R = look_at(C, CENTRE, roll_deg)
    return camera(K, R, C), K, R, C


def grid(nx: int, ny: int, nz: int) -> np.ndarray:
    axes = [np.linspace(-0.5, 0.5, n) if n > 1 else np.zeros(1) for n in (nx, ny, nz)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return CENTRE + pts * EXTENT


def unit_scale(M: np.ndarray) -> np.ndarray:
    M = M / np.linalg.norm(M)
    return M if M[2, 2] >= 0 else -M


camera_params = st.fixed_dictionaries(
    {
        "f": st.floats(400.0, 3000.0),
        "cx": st.floats(250.0, 390.0),
        "cy": st.floats(190.0, 290.0),
        "dist": st.floats(0.8, 2.5),
        "az": st.floats(-60.0, 60.0),
        "el": st.floats(-30.0, 30.0),
        "roll": st.floats(-30.0, 30.0),
    }
)

unit_cube = hnp.arrays(np.float64, 3, elements=st.floats(-0.5, 0.5))


def random_camera(p: dict) -> np.ndarray:
    az, el = np.radians(p["az"]), np.radians(p["el"])
    direction = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    C = CENTRE + p["dist"] * direction
    return camera(intrinsics(p["f"], p["cx"], p["cy"]), look_at(C, CENTRE, p["roll"]), C)
