"""Explicit camera K, R, C of a projection matrix -- the only user of OpenCV in vservo.vs.

The paper never needs these; they cross-check an estimated M against a simulator's camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from vservo.vs.arrays import FloatArray, frozen
from vservo.vs.exceptions import GeometryError
from vservo.vs.projection import normalize_projection

__all__ = ["CameraParams", "decompose"]


@dataclass(frozen=True)
class CameraParams:
    """Explicit camera of a projection matrix, ``M ~ K [R | -R C]``.

    The paper never uses these (its minimalism keeps them implicit in M); they exist to
    cross-check an estimated M against a simulator's true camera.

    Attributes:
        K: (3, 3) upper-triangular intrinsics with K[2, 2] = 1 and positive diagonal.
        R: (3, 3) rotation base -> camera, det R = +1 (camera z = viewing direction).
        C: (3,) camera centre in the base frame [m].
        fx, fy: focal lengths [px]; cx, cy: principal point [px]; skew: K[0, 1].
    """

    K: FloatArray
    R: FloatArray
    C: FloatArray
    fx: float
    fy: float
    cx: float
    cy: float
    skew: float

    @property
    def t(self) -> FloatArray:
        """(3,) translation ``t = -R C`` of ``[R | t]``."""
        return np.asarray(-self.R @ self.C, dtype=np.float64)


def decompose(M: npt.ArrayLike) -> CameraParams:
    """Split ``M`` (3, 4) into K, R, C with ``cv2.decomposeProjectionMatrix``.

    The RQ decomposition is unique only up to the signs of K's columns (and M only up to
    scale), so M is first signed to ``det(M[:, :3]) > 0``, then ``K <- K D``, ``R <- D R`` with
    ``D = diag(sign(K_ii))``; that leaves ``K R`` unchanged and gives fx, fy > 0, det R = +1.

    Raises:
        GeometryError: if ``M[:, :3]`` is singular (an affine camera has no finite centre).
    """
    Mx = normalize_projection(M)
    if abs(np.linalg.det(Mx[:, :3])) < 1e-12 * float(np.linalg.norm(Mx[:, :3])) ** 3:
        raise GeometryError("M[:, :3] is singular: camera centre at infinity (affine camera)")
    K, R, Ch, *_ = cv2.decomposeProjectionMatrix(np.ascontiguousarray(Mx))
    K = np.asarray(K, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    D = np.diag(np.where(np.diag(K) < 0.0, -1.0, 1.0))
    K = K @ D
    R = D @ R
    K = K / K[2, 2]
    if np.linalg.det(R) < 0.0:  # only if det(M3) and det(K) disagree, i.e. a mirrored camera
        raise GeometryError("M describes a mirrored (left-handed) camera: det R would be -1")
    Ch = np.asarray(Ch, dtype=np.float64).ravel()
    if abs(Ch[3]) < 1e-12 * float(np.linalg.norm(Ch)):
        raise GeometryError("camera centre is at infinity")
    C = Ch[:3] / Ch[3]
    return CameraParams(
        K=frozen(K),
        R=frozen(R),
        C=frozen(C),
        fx=float(K[0, 0]),
        fy=float(K[1, 1]),
        cx=float(K[0, 2]),
        cy=float(K[1, 2]),
        skew=float(K[0, 1]),
    )
