"""Conditioning and the pseudo-inverse of eq. (12), with the guard the servo step needs.

* (12)      :func:`pinv` -- ``(J^T J)^-1 J^T``; Section 5's square case is ``J^-1``;
* Section 5 :func:`restrict_columns` -- the plane servo's Y, Z columns of eq. (9).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from vservo.errors import SingularJacobianError
from vservo.vs.arrays import FloatArray
from vservo.vs.exceptions import GeometryError

__all__ = ["DEFAULT_MAX_CONDITION", "condition_number", "pinv", "restrict_columns"]


#: Default guard on cond(J) in :func:`pinv`. Beyond ~1e8 the step ``J^+ (Q* - Q)`` is
#: dominated by measurement noise amplified along the weak direction.
DEFAULT_MAX_CONDITION = 1e8


def condition_number(J: npt.ArrayLike) -> float:
    """2-norm condition number sigma_max / sigma_min of ``J`` (m, n); ``inf`` if rank-deficient.

    For a wide matrix (m < n) the smallest of the n singular values is 0 by construction,
    so the result is ``inf``: ``J^T J`` is singular there.
    """
    A = np.asarray(J, dtype=np.float64)
    if A.ndim != 2 or A.size == 0:
        raise GeometryError(f"condition number needs a non-empty 2D matrix, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        return float("inf")
    m, n = A.shape
    if m < n:
        return float("inf")
    sv = np.linalg.svd(A, compute_uv=False)
    if sv[-1] <= 0.0 or sv[-1] <= sv[0] * np.finfo(np.float64).eps:
        return float("inf")
    return float(sv[0] / sv[-1])


def pinv(J: npt.ArrayLike, *, max_condition: float = DEFAULT_MAX_CONDITION) -> FloatArray:
    """Pseudo-inverse ``J^+ = (J^T J)^-1 J^T`` (eq. 12); ``J^-1`` for square J (Section 5).

    The formula is evaluated through the thin QR factorisation ``J = Q R``, for which
    ``(J^T J)^-1 J^T = R^-1 Q^T`` holds exactly; forming ``J^T J`` explicitly would square
    the condition number and lose half the digits.

    Args:
        J: (m, n) matrix with m >= n.
        max_condition: largest accepted cond(J) = sigma_max / sigma_min.

    Returns:
        (n, m) matrix.

    Raises:
        SingularJacobianError: if cond(J) > ``max_condition`` (the message gives it), if J is
            wide (m < n, so J^T J is singular) or non-finite.
    """
    A = np.asarray(J, dtype=np.float64)
    if A.ndim != 2 or A.size == 0:
        raise SingularJacobianError(f"Jacobian must be a non-empty 2D matrix, got {A.shape}")
    if not np.all(np.isfinite(A)):
        raise SingularJacobianError("Jacobian has non-finite entries")
    m, n = A.shape
    if m < n:
        raise SingularJacobianError(
            f"Jacobian is {m}x{n}: fewer measurement rows than state columns, so J^T J is "
            "singular; add measurements or restrict the state (restrict_columns)"
        )
    cond = condition_number(A)
    if not cond <= max_condition:
        raise SingularJacobianError(
            f"Jacobian is (numerically) singular: condition number {cond:.3g} exceeds "
            f"the limit {max_condition:.3g}; the servo step would amplify image noise "
            "without bound (is the point near the principal plane, or are the cameras' "
            "rays parallel?)"
        )
    if m == n:
        return np.asarray(np.linalg.inv(A), dtype=np.float64)
    Qm, R = np.linalg.qr(A, mode="reduced")
    return np.asarray(np.linalg.solve(R, Qm.T), dtype=np.float64)


def restrict_columns(J: npt.ArrayLike, cols: Sequence[int]) -> FloatArray:
    """Columns ``cols`` of ``J`` (m, n) -> (m, len(cols)) (Section 5).

    The plane servo keeps X fixed, so it uses ``restrict_columns(J, (1, 2))`` -- the Y and Z
    columns of eq. (9) -- which is the square 2x2 matrix the paper inverts.
    """
    A = np.asarray(J, dtype=np.float64)
    if A.ndim != 2:
        raise GeometryError(f"J must be 2D, got shape {A.shape}")
    idx = [int(c) for c in cols]
    if not idx:
        raise GeometryError("restrict_columns needs at least one column")
    if len(set(idx)) != len(idx):
        raise GeometryError(f"duplicate columns in {idx}")
    for c in idx:
        if not 0 <= c < A.shape[1]:
            raise GeometryError(f"column {c} out of range for a matrix with {A.shape[1]} columns")
    return np.array(A[:, idx], dtype=np.float64)
