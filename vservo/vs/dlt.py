"""Projection matrix M from robot-hand samples (paper Section 4): a robust linear DLT.

:func:`estimate_projection` checks its input (shapes, non-finite values, weights, too few
samples), refuses degenerate 3D sample sets (coincident, collinear, coplanar), solves the
Hartley-normalised 2n x 12 system by SVD and drops gross outliers one at a time, reporting
every rejected sample with its reason in a :class:`DltResult`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from vservo.errors import CalibrationError
from vservo.vs.arrays import BoolArray, FloatArray, frozen, frozen_bool
from vservo.vs.exceptions import DegenerateSampleSetError
from vservo.vs.projection import normalize_projection

__all__ = ["MIN_DLT_SAMPLES", "DltResult", "estimate_projection"]


#: M has 11 degrees of freedom and each sample gives two equations, so 6 is the least that
#: determines it (5.5 rounded up).
MIN_DLT_SAMPLES = 6

# Rayleigh median / sigma: residual *distances* of isotropic 2D Gaussian noise are Rayleigh
# distributed, so median(r) / sqrt(2 ln 2) estimates the per-axis noise sigma.
_RAYLEIGH_MEDIAN = float(np.sqrt(2.0 * np.log(2.0)))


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
        M=frozen(M),
        rms_px=rms,
        max_px=float(np.max(r_in)),
        residuals_px=frozen(resid),
        inliers=frozen_bool(inliers),
        rejected=rejected,
        n_used=int(inliers.sum()),
        condition=cond,
    )
