"""Projective geometry of the camera-manipulator relation (paper Sections 3, 4, 5, 8, 10).

Everything here is pure numpy (OpenCV only for :func:`decompose`). Points are in the
manipulator base frame in metres, image points in pixels with OpenCV's convention (pixel
centres at integer coordinates, x to the right, y down).

Equations implemented, numbered as in the paper:

* (4)-(8)  :func:`project` -- ``p = (1/xi) M P`` with ``xi = m3 . P``;
* (9)      :func:`jacobian` -- the 2x3 image Jacobian of ``f_pr``, written out element-wise;
* (11)     :func:`stacked_jacobian` -- Jacobians of several cameras joined row-wise;
* (12)     :func:`pinv` -- ``(J^T J)^-1 J^T``; Section 5's square case is ``J^-1``;
* Section 4 :func:`estimate_projection` -- linear DLT from robot-hand samples;
* Section 5 :func:`restrict_columns`, :func:`optical_axis` -- plane servo and the axis from two
  servoed points;
* Section 10 :func:`triangulate` -- the look-and-move baseline.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from vservo.errors import CalibrationError, SingularJacobianError, VservoError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "DEFAULT_MAX_CONDITION",
    "MIN_DLT_SAMPLES",
    "BoolArray",
    "CameraParams",
    "DegenerateSampleSetError",
    "DltResult",
    "FloatArray",
    "GeometryError",
    "Line",
    "PrincipalPlaneError",
    "back_project_ray",
    "condition_number",
    "decompose",
    "estimate_projection",
    "image_center",
    "jacobian",
    "line_angle_deg",
    "line_closest_distance",
    "line_distance_at",
    "normalize_projection",
    "optical_axis",
    "pinv",
    "principal_ray",
    "project",
    "restrict_columns",
    "stacked_jacobian",
    "triangulate",
]

#: Default guard on cond(J) in :func:`pinv`. Beyond ~1e8 the step ``J^+ (Q* - Q)`` is
#: dominated by measurement noise amplified along the weak direction.
DEFAULT_MAX_CONDITION = 1e8

#: M has 11 degrees of freedom and each sample gives two equations, so 6 is the least that
#: determines it (5.5 rounded up).
MIN_DLT_SAMPLES = 6

# |xi| below this fraction of the magnitudes that make it up counts as "on the principal plane":
# the projection there is numerically meaningless, not merely large.
_PRINCIPAL_PLANE_RTOL = 1e-12

# Rayleigh median / sigma: residual *distances* of isotropic 2D Gaussian noise are Rayleigh
# distributed, so median(r) / sqrt(2 ln 2) estimates the per-axis noise sigma.
_RAYLEIGH_MEDIAN = float(np.sqrt(2.0 * np.log(2.0)))


class GeometryError(VservoError, ValueError):
    """A geometric quantity has no finite answer (point on the principal plane, parallel rays,
    degenerate line)."""


class PrincipalPlaneError(GeometryError):
    """``xi = m3 . P`` is ~0: the point lies on the camera's principal plane and has no image."""


class DegenerateSampleSetError(CalibrationError):
    """The 3D samples do not span space (coplanar, collinear or coincident)."""


# --------------------------------------------------------------------------- helpers


def _as_matrix34(M: npt.ArrayLike, what: str = "M") -> FloatArray:
    arr = np.asarray(M, dtype=np.float64)
    if arr.shape != (3, 4):
        raise GeometryError(f"{what} must be a 3x4 projection matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{what} contains non-finite entries")
    return arr


def _as_point3(P: npt.ArrayLike, what: str = "P") -> FloatArray:
    arr = np.asarray(P, dtype=np.float64)
    if arr.shape != (3,):
        raise GeometryError(f"{what} must be a 3-vector (X, Y, Z), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{what} contains non-finite entries: {arr}")
    return arr


def _frozen(a: FloatArray) -> FloatArray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.flags.writeable = False
    return a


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


# --------------------------------------------------------------------------- eq. (6)-(8)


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

    Args:
        M: (3, 4) projection matrix, any scale.
        P: (3,) point or (N, 3) points in the manipulator base frame [m].

    Returns:
        (2,) or (N, 2) image coordinates ``(x, y)`` [px]; the third homogeneous coordinate
        ``f_pr_3`` is 1 by construction of ``xi`` and is dropped.

    Raises:
        PrincipalPlaneError: if ``xi = m3 . P`` is ~0 for any point.
        GeometryError: on bad shapes or non-finite input.
    """
    Mx = _as_matrix34(M)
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


# --------------------------------------------------------------------------- eq. (9), (11)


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
    Mx = _as_matrix34(M)
    Ph = np.append(_as_point3(P), 1.0)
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


# --------------------------------------------------------------------------- eq. (12)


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


def image_center(width: int, height: int) -> FloatArray:
    """Centre of a ``width`` x ``height`` image [px] -> (2,), in OpenCV pixel convention.

    Pixel centres sit at integer coordinates, so the centre of a 640x480 image is
    (319.5, 239.5). This is Q* of the plane servo (Section 5).
    """
    if width <= 0 or height <= 0:
        raise GeometryError(f"image size must be positive, got {width}x{height}")
    return np.array([(width - 1) / 2.0, (height - 1) / 2.0], dtype=np.float64)


# --------------------------------------------------------------------------- Section 4: DLT


@dataclass(frozen=True)
class DltResult:
    """Outcome of :func:`estimate_projection`.

    Attributes:
        M: (3, 4) projection matrix, scaled so ``||m3[:3]|| = 1`` and signed so that the
            samples have ``xi > 0`` (then ``xi`` is the depth in metres).
        rms_px: RMS reprojection error over the inliers [px].
        max_px: largest inlier reprojection error [px].
        residuals_px: (N,) reprojection error of every sample (rejected ones included) [px].
        inliers: (N,) bool mask of the samples used in the final fit.
        rejected: ``(index, reason)`` for every sample left out, in rejection order.
        n_used: number of inliers.
        condition: sigma_1 / sigma_11 of the Hartley-normalised 2n x 12 design matrix
            (sigma_12 is the fit residual, ~0 for exact data, so it is not the relevant
            denominator); large values mean the null space -- hence M -- is poorly determined.
    """

    M: FloatArray
    rms_px: float
    max_px: float
    residuals_px: FloatArray
    inliers: BoolArray
    rejected: list[tuple[int, str]] = field(default_factory=list)
    n_used: int = 0
    condition: float = float("nan")


def _hartley(points: FloatArray, target: float) -> FloatArray:
    """Similarity T (d+1, d+1) moving the centroid to 0 and the mean distance to ``target``."""
    d = points.shape[1]
    c = points.mean(axis=0)
    mean_dist = float(np.mean(np.linalg.norm(points - c, axis=1)))
    if not mean_dist > 0.0:
        raise DegenerateSampleSetError(
            f"all {points.shape[0]} samples coincide in {d}D; Hartley normalisation is undefined"
        )
    s = target / mean_dist
    T = np.eye(d + 1)
    T[:d, :d] *= s
    T[:d, d] = -s * c
    return T


def _check_spread(P: FloatArray, tol: float) -> None:
    centred = P - P.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if not sv[0] > 0.0:
        raise DegenerateSampleSetError(
            f"degenerate calibration set: all {P.shape[0]} 3D samples coincide"
        )
    rel = sv / sv[0]
    if rel[1] < tol:
        raise DegenerateSampleSetError(
            "degenerate calibration set: the 3D samples are collinear (singular values of "
            f"the centred points {sv[0]:.3g}, {sv[1]:.3g}, {sv[2]:.3g}); M needs samples "
            "spanning a volume -- move the hand in all three directions"
        )
    if rel[2] < tol:
        raise DegenerateSampleSetError(
            "degenerate calibration set: the 3D samples are coplanar (singular values of "
            f"the centred points {sv[0]:.3g}, {sv[1]:.3g}, {sv[2]:.3g}); a planar set leaves "
            "M undetermined -- add samples off the plane"
        )


def _dlt_fit(P: FloatArray, p: FloatArray, w: FloatArray) -> tuple[FloatArray, float]:
    T3 = _hartley(P, np.sqrt(3.0))
    T2 = _hartley(p, np.sqrt(2.0))
    n = P.shape[0]
    Pn = np.hstack([P, np.ones((n, 1))]) @ T3.T
    pn = np.hstack([p, np.ones((n, 1))]) @ T2.T
    A = np.zeros((2 * n, 12))
    A[0::2, 0:4] = Pn
    A[0::2, 8:12] = -pn[:, 0:1] * Pn
    A[1::2, 4:8] = Pn
    A[1::2, 8:12] = -pn[:, 1:2] * Pn
    sw = np.sqrt(w)
    A[0::2] *= sw[:, None]
    A[1::2] *= sw[:, None]
    _, sv, vt = np.linalg.svd(A, full_matrices=False)
    cond = float(sv[0] / sv[10]) if sv[10] > 0 else float("inf")
    Mn = vt[-1].reshape(3, 4)
    M = np.linalg.solve(T2, Mn @ T3)
    return np.asarray(M, dtype=np.float64), cond


def normalize_projection(M: npt.ArrayLike, P_front: npt.ArrayLike | None = None) -> FloatArray:
    """Rescale ``M`` (3, 4) so ``||m3[:3]|| = 1`` and fix its sign.

    With ``P_front`` ((N, 3) points known to be in front of the camera) the sign makes their
    median ``xi`` positive; without it, ``det(M[:, :3]) > 0`` (the sign of a physical camera
    ``K [R | t]`` with det R = +1). Under this scaling ``xi`` is the depth along the optical
    axis in the units of P, which makes different estimates of M directly comparable.
    """
    Mx = _as_matrix34(M)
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


def _reprojection(M: FloatArray, P: FloatArray, p: FloatArray) -> FloatArray:
    Ph = np.hstack([P, np.ones((P.shape[0], 1))])
    MP = Ph @ M.T
    xi = MP[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        proj = MP[:, :2] / xi[:, None]
    r = np.linalg.norm(proj - p, axis=1)
    # A sample on the principal plane of the fitted M has no image: an infinite residual
    # makes it the first candidate for rejection rather than poisoning the statistics.
    return np.where(np.isfinite(r), r, np.inf)


def estimate_projection(
    P_base_m: npt.ArrayLike,
    p_px: npt.ArrayLike,
    *,
    weights: npt.ArrayLike | None = None,
    outlier_px: float | None = 1.0,
    outlier_k: float = 4.0,
    max_outlier_fraction: float = 0.3,
    degeneracy_tol: float = 1e-3,
    max_rms_px: float | None = None,
) -> DltResult:
    """Projection matrix from corresponding 3D hand positions and 2D hand-tip images (Sec. 4).

    Linear DLT: both point sets are Hartley-normalised (3D: centroid at 0, mean distance
    sqrt(3); 2D: mean distance sqrt(2)), the 2n x 12 system ``A m = 0`` is solved by SVD, the
    result de-normalised and scaled by :func:`normalize_projection`.

    Outlier rule (skipped when ``outlier_px is None``): after each fit, with inlier residuals
    r, the per-axis noise is estimated robustly as ``sigma = median(r) / sqrt(2 ln 2)`` (the
    Rayleigh median) and the threshold is ``max(outlier_px, outlier_k * sigma)``. While the
    worst inlier exceeds it, that single sample is dropped and M re-fitted -- one at a time,
    because a gross outlier drags the fit and can make good neighbours look bad. Starting
    from a least-squares fit, this copes with a minority of gross outliers (tested: 12 of 45
    samples moved by 20 px are all found); data corrupted beyond that drag the first fit so
    far that the robust scale itself is inflated, which shows as a large ``rms_px`` --
    ``max_rms_px`` turns that into an error.

    Args:
        P_base_m: (N, 3) hand positions in the manipulator base frame [m].
        p_px: (N, 2) detected hand-tip image positions [px].
        weights: optional (N,) non-negative confidences; each sample's two equations are
            scaled by sqrt(weight). Zero-weight samples are left out (reported in ``rejected``).
        outlier_px: floor of the rejection threshold [px]; ``None`` disables rejection.
        outlier_k: multiple of the robust sigma above which a residual is an outlier.
        max_outlier_fraction: rejecting more than this fraction of the samples means the data
            (not a few samples) are bad, which raises instead.
        degeneracy_tol: relative singular value of the centred 3D samples below which the set
            counts as collinear/coplanar.
        max_rms_px: if given, a final inlier RMS above it raises (acceptance limit).

    Raises:
        CalibrationError: fewer than 6 usable samples, non-finite input, shape mismatch,
            too many outliers, or RMS above ``max_rms_px``;
            :class:`DegenerateSampleSetError` for coplanar, collinear or coincident 3D samples.
    """
    P = np.asarray(P_base_m, dtype=np.float64)
    p = np.asarray(p_px, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3:
        raise CalibrationError(f"3D samples must have shape (N, 3), got {P.shape}")
    if p.ndim != 2 or p.shape[1] != 2:
        raise CalibrationError(f"image samples must have shape (N, 2), got {p.shape}")
    if P.shape[0] != p.shape[0]:
        raise CalibrationError(
            f"sample count mismatch: {P.shape[0]} 3D positions vs {p.shape[0]} image points"
        )
    n = P.shape[0]
    bad = ~(np.all(np.isfinite(P), axis=1) & np.all(np.isfinite(p), axis=1))
    if np.any(bad):
        raise CalibrationError(
            f"non-finite (NaN/inf) calibration input in {int(bad.sum())} sample(s), first at "
            f"index {int(np.flatnonzero(bad)[0])}; drop undetected hand tips before fitting"
        )
    if weights is None:
        w = np.ones(n)
    else:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (n,):
            raise CalibrationError(f"weights must have shape ({n},), got {w.shape}")
        if not np.all(np.isfinite(w)) or np.any(w < 0.0):
            raise CalibrationError("weights must be finite and non-negative")
    if n < MIN_DLT_SAMPLES:
        raise CalibrationError(
            f"too few calibration samples: {n} given, at least {MIN_DLT_SAMPLES} needed "
            "(M has 11 degrees of freedom, each sample gives 2 equations)"
        )

    inliers = w > 0.0
    rejected: list[tuple[int, str]] = [
        (int(i), "zero weight (confidence 0)") for i in np.flatnonzero(~inliers)
    ]
    max_reject = int(np.floor(max_outlier_fraction * n))
    rounds = 0
    while True:
        n_in = int(inliers.sum())
        if n_in < MIN_DLT_SAMPLES:
            raise CalibrationError(
                f"too few usable calibration samples: {n_in} of {n} remain after "
                f"{len(rejected)} rejection(s), at least {MIN_DLT_SAMPLES} needed"
            )
        _check_spread(P[inliers], degeneracy_tol)
        M, cond = _dlt_fit(P[inliers], p[inliers], w[inliers])
        M = normalize_projection(M, P[inliers])
        resid = _reprojection(M, P, p)
        r_in = resid[inliers]
        if outlier_px is None:
            break
        finite_r = r_in[np.isfinite(r_in)]
        sigma = float(np.median(finite_r)) / _RAYLEIGH_MEDIAN if finite_r.size else 0.0
        thr = max(float(outlier_px), outlier_k * sigma)
        in_idx = np.flatnonzero(inliers)
        worst = int(in_idx[int(np.argmax(r_in))])
        if not resid[worst] > thr:
            break
        n_outliers = len(rejected) - int((w <= 0.0).sum()) + 1
        if n_outliers > max_reject:
            raise CalibrationError(
                f"too many outliers: rejecting sample {worst} would make {n_outliers} of {n} "
                f"(limit {max_outlier_fraction:.0%}); residual {resid[worst]:.3g} px vs "
                f"threshold {thr:.3g} px -- check the hand-tip detector or the 3D/2D pairing"
            )
        if n_in - 1 < MIN_DLT_SAMPLES:
            raise CalibrationError(
                f"outlier rejection would leave {n_in - 1} samples, at least {MIN_DLT_SAMPLES} "
                f"needed (sample {worst} residual {resid[worst]:.3g} px > {thr:.3g} px)"
            )
        rounds += 1
        rejected.append(
            (
                worst,
                f"reprojection residual {resid[worst]:.3f} px > threshold {thr:.3f} px "
                f"(max(outlier_px={outlier_px:g}, {outlier_k:g} x robust sigma {sigma:.3f})) "
                f"in rejection round {rounds}",
            )
        )
        inliers[worst] = False

    r_in = resid[inliers]
    rms = float(np.sqrt(np.mean(r_in**2)))
    if max_rms_px is not None and not rms <= max_rms_px:
        raise CalibrationError(
            f"calibration fit too poor: inlier RMS {rms:.3g} px > max_rms_px {max_rms_px:g} "
            f"({int(inliers.sum())} samples used, {len(rejected)} rejected)"
        )
    return DltResult(
        M=_frozen(M),
        rms_px=rms,
        max_px=float(np.max(r_in)),
        residuals_px=_frozen(resid),
        inliers=_frozen_bool(inliers),
        rejected=rejected,
        n_used=int(inliers.sum()),
        condition=cond,
    )


def _frozen_bool(a: BoolArray) -> BoolArray:
    b = np.array(a, dtype=np.bool_, copy=True)
    b.flags.writeable = False
    return b


# --------------------------------------------------------------------------- Section 10


def triangulate(
    Ms: Sequence[npt.ArrayLike],
    ps: Sequence[npt.ArrayLike] | npt.ArrayLike,
    *,
    max_condition: float = DEFAULT_MAX_CONDITION,
) -> FloatArray:
    """Linear least-squares (DLT) 3D point from its images in k >= 2 cameras (Section 10).

    Each camera contributes ``x m3 - m1`` and ``y m3 - m2`` as rows of ``A (X, 1)^T = 0``;
    the inhomogeneous 2k x 3 part is solved by least squares. Every M is first scaled to
    ``||m3[:3]|| = 1`` so each row's algebraic error is depth x pixel error, comparable across
    cameras regardless of how each M was scaled.

    Args:
        Ms: k (3, 4) projection matrices.
        ps: k image points (2,) [px], or a (k, 2) array.

    Returns:
        (3,) point [m].

    Raises:
        GeometryError: fewer than 2 views, count mismatch, non-finite input, or (near)
            parallel rays (condition of the 2k x 3 system above ``max_condition``).
    """
    pts = np.asarray(ps, dtype=np.float64)
    if len(Ms) < 2:
        raise GeometryError(f"triangulation needs at least 2 cameras, got {len(Ms)}")
    if pts.shape != (len(Ms), 2):
        raise GeometryError(f"need one (x, y) per camera: {len(Ms)} cameras, points {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise GeometryError("image points contain non-finite values")
    rows = []
    for M, (x, y) in zip(Ms, pts, strict=True):
        Mx = normalize_projection(M)
        rows.append(x * Mx[2] - Mx[0])
        rows.append(y * Mx[2] - Mx[1])
    A = np.array(rows)
    cond = condition_number(A[:, :3])
    if not cond <= max_condition:
        raise GeometryError(
            f"cannot triangulate: the viewing rays are (nearly) parallel (condition {cond:.3g})"
        )
    X, *_ = np.linalg.lstsq(A[:, :3], -A[:, 3], rcond=None)
    return np.asarray(X, dtype=np.float64)


# --------------------------------------------------------------------------- decomposition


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
        K=_frozen(K),
        R=_frozen(R),
        C=_frozen(C),
        fx=float(K[0, 0]),
        fy=float(K[1, 1]),
        cx=float(K[0, 2]),
        cy=float(K[1, 2]),
        skew=float(K[0, 1]),
    )


# --------------------------------------------------------------------------- lines / axes


@dataclass(frozen=True)
class Line:
    """3D line ``point + t * direction``; ``direction`` is a unit (3,) vector."""

    point: FloatArray
    direction: FloatArray

    def __post_init__(self) -> None:
        p = _as_point3(self.point, "line point")
        d = _as_point3(self.direction, "line direction")
        nd = float(np.linalg.norm(d))
        if not nd > 0.0:
            raise GeometryError("line direction must be non-zero")
        object.__setattr__(self, "point", _frozen(p))
        object.__setattr__(self, "direction", _frozen(d / nd))

    def at(self, t: float) -> FloatArray:
        """(3,) point at parameter ``t`` [m along the line]."""
        return np.asarray(self.point + t * self.direction, dtype=np.float64)

    def closest_point(self, X: npt.ArrayLike) -> FloatArray:
        """(3,) foot of the perpendicular from ``X`` (3,) onto the line."""
        Xp = _as_point3(X, "X")
        return self.at(float((Xp - self.point) @ self.direction))

    def distance_to_point(self, X: npt.ArrayLike) -> float:
        """Perpendicular distance of ``X`` (3,) from the line."""
        Xp = _as_point3(X, "X")
        return float(np.linalg.norm(Xp - self.closest_point(Xp)))


def optical_axis(P1: npt.ArrayLike, P2: npt.ArrayLike) -> Line:
    """Estimated optical axis through the two servoed points (Section 5).

    ``P1``, ``P2`` (3,) are where the hand tip reached the image centre on the planes
    X = X1 and X = X2. The line starts at P1 and points towards P2.
    """
    a = _as_point3(P1, "P1")
    b = _as_point3(P2, "P2")
    d = b - a
    if not float(np.linalg.norm(d)) > 0.0:
        raise GeometryError("optical_axis needs two distinct points; P1 == P2")
    return Line(point=a, direction=d)


def line_angle_deg(l1: Line, l2: Line) -> float:
    """Angle between two (undirected) lines in degrees, in [0, 90]."""
    c = abs(float(l1.direction @ l2.direction))
    s = float(np.linalg.norm(np.cross(l1.direction, l2.direction)))
    # atan2 keeps precision for nearly parallel lines, where arccos(c) does not.
    return float(np.degrees(np.arctan2(s, c)))


def line_distance_at(l1: Line, l2: Line, X: npt.ArrayLike) -> float:
    """Distance between the lines *measured at the point of l1 nearest X*.

    That point A is the foot of X on ``l1``; the result is the perpendicular distance from
    A to ``l2``. This is the error that matters when an object is carried along the
    estimated axis ``l1`` to a place near X (e.g. the inspection distance), unlike the
    closest-approach distance (:func:`line_closest_distance`), which can be ~0 for two lines
    that cross far away and diverge where the hand is.
    """
    return l2.distance_to_point(l1.closest_point(X))


def line_closest_distance(l1: Line, l2: Line) -> float:
    """Closest-approach (common perpendicular) distance between two lines."""
    n = np.cross(l1.direction, l2.direction)
    nn = float(np.linalg.norm(n))
    if nn < 1e-12:  # parallel: any point of l1 will do
        return l2.distance_to_point(l1.point)
    return float(abs((l2.point - l1.point) @ n) / nn)


def _camera_centre(Mx: FloatArray) -> FloatArray:
    M3 = Mx[:, :3]
    if abs(np.linalg.det(M3)) < 1e-12 * float(np.linalg.norm(M3)) ** 3:
        raise GeometryError("M[:, :3] is singular: camera centre at infinity (affine camera)")
    return np.asarray(-np.linalg.solve(M3, Mx[:, 3]), dtype=np.float64)


def principal_ray(M: npt.ArrayLike) -> Line:
    """True optical axis of ``M`` (3, 4): through the camera centre along the viewing direction.

    The centre is the null space of M, ``C = -M[:, :3]^-1 m4``. The direction is m3[:3],
    sign-corrected by ``det(M[:, :3])`` so it points to the front whatever sign M carries
    (``v = det(M3) m3``, Hartley & Zisserman 6.2.3). It passes through the principal point
    (cx, cy), which is near but not at the image centre the paper servos to.
    """
    Mx = normalize_projection(M)  # fixes det(M3) > 0, so m3[:3] already points forward
    return Line(point=_camera_centre(Mx), direction=Mx[2, :3])


def back_project_ray(M: npt.ArrayLike, p: npt.ArrayLike) -> Line:
    """Viewing ray of pixel ``p`` (2,): from the camera centre, directed into the scene.

    The ray through :func:`image_center` is what the Section 5 servo actually estimates.
    """
    Mx = normalize_projection(M)
    pp = np.asarray(p, dtype=np.float64)
    if pp.shape != (2,) or not np.all(np.isfinite(pp)):
        raise GeometryError(f"p must be a finite (x, y), got {pp}")
    d = np.linalg.solve(Mx[:, :3], np.array([pp[0], pp[1], 1.0]))
    if float(Mx[2, :3] @ d) < 0.0:  # xi grows along the ray only towards the front
        d = -d
    return Line(point=_camera_centre(Mx), direction=d)
