"""The camera model of the paper: projection (eqs. 4-8) and its image Jacobian (9, 11).

* (4)-(8) :func:`project` -- ``p = (1/xi) M P`` with ``xi = m3 . P``;
* (9)     :func:`jacobian` -- the 2x3 image Jacobian of ``f_pr``, written out element-wise;
* (11)    :func:`stacked_jacobian` -- Jacobians of several cameras joined row-wise;
* :func:`normalize_projection` -- the scale and sign of M that make ``xi`` the depth;
* :func:`image_center` -- Q* of the plane servo (Section 5).

M is a (3, 4) matrix of any scale and sign; points are in the manipulator base frame [m],
image points in pixels (OpenCV convention: pixel centres at integer coordinates).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from vservo.vs.arrays import FloatArray, as_matrix34, as_point3
from vservo.vs.exceptions import GeometryError, PrincipalPlaneError

__all__ = [
    "image_center",
    "jacobian",
    "normalize_projection",
    "project",
    "stacked_jacobian",
]


# |xi| below this fraction of the magnitudes that make it up counts as "on the principal plane":
# the projection there is numerically meaningless, not merely large.
_PRINCIPAL_PLANE_RTOL = 1e-12


def _xi_guard(M: FloatArray, Ph: FloatArray, xi: FloatArray) -> None:
    # Relative guard: xi is a sum of products, so compare it with the size of those products.
    scale = np.abs(Ph) @ np.abs(M[2])
    bad = np.abs(xi) <= _PRINCIPAL_PLANE_RTOL * np.maximum(scale, np.finfo(np.float64).tiny)
    if np.any(bad):
        idx = np.flatnonzero(bad)
        raise PrincipalPlaneError(
            f"xi = m3.P is ~0 for {idx.size} point(s) (first index {int(idx[0])}, "
            f"P = {Ph[idx[0], :3]}): the point lies on the camera's principal plane and "
            "has no finite image"
        )


def project(M: npt.ArrayLike, P: npt.ArrayLike) -> FloatArray:
    """Image of manipulator point(s) ``P`` under projection matrix ``M`` (eqs. 6-8, ``f_pr``).

    The argument order is ``project(M, P)``: the matrix first, then the point(s), as in
    ``p = (1/xi) M P``. The result keeps the shape of ``P``: one point in, one pixel out;
    N points in, N pixels out.

    Args:
        M: (3, 4) projection matrix of any scale and sign (``c M`` gives the same image for
            every c != 0, since ``xi`` scales with it).
        P: (3,) point or (N, 3) points in the manipulator base frame [m].

    Returns:
        (2,) for a (3,) ``P``, (N, 2) for an (N, 3) ``P``: image coordinates ``(x, y)`` [px];
        the third homogeneous coordinate ``f_pr_3`` is 1 by construction of ``xi`` and is
        dropped.

    Raises:
        PrincipalPlaneError: if ``xi = m3 . P`` is ~0 for any point.
        GeometryError: on bad shapes or non-finite input.
    """
    Mx = as_matrix34(M)
    pts = np.asarray(P, dtype=np.float64)
    single = pts.ndim == 1
    if single:
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise GeometryError(f"P must have shape (3,) or (N, 3), got {np.shape(P)}")
    if not np.all(np.isfinite(pts)):
        raise GeometryError("P contains non-finite coordinates")
    Ph = np.hstack([pts, np.ones((pts.shape[0], 1))])
    MP = Ph @ Mx.T  # rows: (m1.P, m2.P, m3.P)
    xi = MP[:, 2]
    _xi_guard(Mx, Ph, xi)
    p = MP[:, :2] / xi[:, None]
    return p[0] if single else p


def jacobian(M: npt.ArrayLike, P: npt.ArrayLike) -> FloatArray:
    """Image Jacobian ``J(P)`` of ``f_pr`` (eq. 9), element by element as in the paper.

    ``J[i, j] = (m_(i+1)(j+1) * (m3.P) - m_3(j+1) * (m_(i+1).P)) / (m3.P)^2`` for rows
    i in {x, y} and columns j in {X, Y, Z}.

    Args:
        M: (3, 4) projection matrix.
        P: (3,) point [m].

    Returns:
        (2, 3) matrix [px/m].

    Raises:
        PrincipalPlaneError: if ``m3 . P`` is ~0.
    """
    Mx = as_matrix34(M)
    Ph = np.append(as_point3(P), 1.0)
    m1P = float(Mx[0] @ Ph)
    m2P = float(Mx[1] @ Ph)
    m3P = float(Mx[2] @ Ph)
    _xi_guard(Mx, Ph[None, :], np.array([m3P]))
    den = m3P * m3P
    J = np.empty((2, 3), dtype=np.float64)
    for j in range(3):
        J[0, j] = (Mx[0, j] * m3P - Mx[2, j] * m1P) / den
        J[1, j] = (Mx[1, j] * m3P - Mx[2, j] * m2P) / den
    return J


def stacked_jacobian(Ms: Sequence[npt.ArrayLike], P: npt.ArrayLike) -> FloatArray:
    """Jacobians of k cameras at the same point joined row-wise (eq. 11).

    Args:
        Ms: k (3, 4) projection matrices, k >= 1 (k = 2 for the stereo head).
        P: (3,) point [m].

    Returns:
        (2k, 3) matrix; rows ``2i, 2i+1`` belong to camera i, matching ``Q = (p_1, ..., p_k)``
        of eq. (13).
    """
    if len(Ms) == 0:
        raise GeometryError("stacked_jacobian needs at least one projection matrix")
    return np.vstack([jacobian(M, P) for M in Ms])


def normalize_projection(M: npt.ArrayLike, P_front: npt.ArrayLike | None = None) -> FloatArray:
    """Rescale ``M`` (3, 4) so ``||m3[:3]|| = 1`` and fix its sign.

    With ``P_front`` ((N, 3) points known to be in front of the camera) the sign makes their
    median ``xi`` positive; without it, ``det(M[:, :3]) > 0`` (the sign of a physical camera
    ``K [R | t]`` with det R = +1). Under this scaling ``xi`` is the depth along the optical
    axis in the units of P, which makes different estimates of M directly comparable.
    """
    Mx = as_matrix34(M)
    n3 = float(np.linalg.norm(Mx[2, :3]))
    if not n3 > 0.0:
        raise GeometryError("m3[:3] is zero: M is not a finite (perspective) camera")
    Mx = Mx / n3
    if P_front is None:
        if np.linalg.det(Mx[:, :3]) < 0.0:
            Mx = -Mx
        return Mx
    pts = np.atleast_2d(np.asarray(P_front, dtype=np.float64))
    xi = np.hstack([pts, np.ones((pts.shape[0], 1))]) @ Mx[2]
    if np.median(xi) < 0.0:
        Mx = -Mx
    return Mx


def image_center(width: int, height: int) -> FloatArray:
    """Centre of a ``width`` x ``height`` image [px] -> (2,), in OpenCV pixel convention.

    Pixel centres sit at integer coordinates, so the centre of a 640x480 image is
    (319.5, 239.5). This is Q* of the plane servo (Section 5).
    """
    if width <= 0 or height <= 0:
        raise GeometryError(f"image size must be positive, got {width}x{height}")
    return np.array([(width - 1) / 2.0, (height - 1) / 2.0], dtype=np.float64)
