"""Array types and input checks shared by the servoing maths.

Points are in the manipulator base frame in metres, image points in pixels with OpenCV's
convention (pixel centres at integer coordinates, x to the right, y down). Results handed
out in frozen dataclasses are read-only copies, so a caller cannot change a fitted M or a
line in place.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from vservo.vs.exceptions import GeometryError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "BoolArray",
    "FloatArray",
    "as_matrix34",
    "as_point3",
    "as_vector",
    "frozen",
    "frozen_bool",
]


def as_matrix34(M: npt.ArrayLike, what: str = "M") -> FloatArray:
    """``M`` as a finite (3, 4) float array; ``what`` names it in the error."""
    arr = np.asarray(M, dtype=np.float64)
    if arr.shape != (3, 4):
        raise GeometryError(f"{what} must be a 3x4 projection matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{what} contains non-finite entries")
    return arr


def as_point3(P: npt.ArrayLike, what: str = "P") -> FloatArray:
    """``P`` as a finite (3,) float array; ``what`` names it in the error."""
    arr = np.asarray(P, dtype=np.float64)
    if arr.shape != (3,):
        raise GeometryError(f"{what} must be a 3-vector (X, Y, Z), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{what} contains non-finite entries: {arr}")
    return arr


def as_vector(x: npt.ArrayLike) -> FloatArray:
    """A flat (n,) float copy of ``x``, whatever its shape (Q, Q*, S_v, C)."""
    return np.array(x, dtype=np.float64).reshape(-1)


def frozen(a: FloatArray) -> FloatArray:
    """A read-only float copy of ``a`` (same shape)."""
    a = np.array(a, dtype=np.float64, copy=True)
    a.flags.writeable = False
    return a


def frozen_bool(a: BoolArray) -> BoolArray:
    """A read-only bool copy of ``a`` (same shape)."""
    b = np.array(a, dtype=np.bool_, copy=True)
    b.flags.writeable = False
    return b
