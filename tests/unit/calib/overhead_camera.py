"""A known overhead camera for the unit tests of its calibration and of the grasp plans."""

from __future__ import annotations

import math

import numpy as np


def overhead_camera() -> np.ndarray:
    """(3, 4) P of a camera 1 m above the objects area looking down (12 mm, 10 um pixels),
    tilted 3 deg."""
    f = 0.012 / 1e-5
    K = np.array([[f, 0, 320.0], [0, f, 240.0], [0, 0, 1]])
    a = math.radians(3.0)
    R = np.array([[0, -1, 0], [-math.cos(a), 0, math.sin(a)], [-math.sin(a), 0, -math.cos(a)]])
    C = np.array([0.5, 0.45, 1.0])
    return K @ np.column_stack([R, -R @ C])


def project(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(N, 2) pixels of base-frame points (N, 3)."""
    x = np.column_stack([X, np.ones(len(X))]) @ P.T
    return x[:, :2] / x[:, 2:3]
