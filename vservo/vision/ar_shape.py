"""The autoregressive boundary descriptor of Dubois and Glanz (the paper's ref. [3], Section 7).

The boundary of a region is walked at equal arc length; at each of ``N`` samples (32) its
distance r(k) from the region's centre of gravity is taken. The normalised sequence
x(k) = r(k) / mean(r) - 1 is modelled as a circular autoregressive process of order ``p``
(6),

    x(k) = sum_{j=1..p} theta_j x(k - j) + e(k),

fitted by least squares over all ``N`` cyclic equations -- and over every phase of the
sampling at once: the boundary is sampled ``oversample`` (8) times more densely and the
lags are taken in steps of ``oversample`` fine samples, which is the same fit summed over
the 8 interleaved N-sample sequences. The feature vector is

    (theta_1 .. theta_p,  w_s log10 sqrt(sigma_x^2 + floor^2),  w_e log10(sigma_e / sigma_x))

where sigma_x is the standard deviation of x (how far from round the shape is, relative to
its size) and sigma_e that of the residual e (how little of x the model predicts: Dubois'
residual-variance term). Distances between shapes are Euclidean on this vector.

Invariance (tested in ``tests/unit/vision/test_ar_shape.py``):

* translation -- radii are taken from the region's own centre of gravity: exact for a
  whole-pixel move, up to the mask's pixels otherwise;
* rotation -- arc length and radii do not change under rotation; what remains is the
  pixel grid, low-passed by the smoothing below;
* starting point and direction -- the normal equations of a circular fit contain only the
  circular autocovariance of x, which a cyclic shift or a reversal leaves unchanged: a
  shifted or reversed radius sequence gives the same descriptor exactly
  (:func:`ar_descriptor_of_radii`); a boundary started anywhere else differs by the re-sampling
  of a low-passed curve at 1 / (8 N) of its length. (A mirror image has the same descriptor.)
* scale -- radii are divided by their mean, samples are spaced by a fixed fraction of the
  perimeter and the smoothing is set in samples; the one absolute quantity is the boundary's
  digitisation noise (``noise_px``), which only matters for shapes whose radius varies at the
  pixel level (a circle).

Resolution, on the synthetic set (``python -m vservo.vision.confusion``): from 44 px
equivalent diameter up every shape at any pose is nearest its own; every shape but the
cell's two rectangles (aspect 1.45 and 1.6, which in the cell are a peg and its own hole)
from 30 px up. Below 44 px those two can swap at poses aligned with the pixel grid.

A mask's contour (through the centres of its edge pixels) is moved half a pixel outwards
(``MASK_EDGE_OFFSET_PX``) onto the region's edge before sampling. Two stabilisers, both
stated in :class:`ArParams`: the least squares is loaded with
``ridge * sigma_x^2 + (noise_px / mean r)^2`` on its diagonal (a regular shape's radius
sequence is nearly deterministic, so the bare normal equations are ill-conditioned and the
coefficients would follow pixel noise), and the spread term has a floor (below 2 % of the
radius a boundary counts as round).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from vservo.vision.errors import ShapeError
from vservo.vs.arrays import FloatArray, frozen

__all__ = [
    "MASK_EDGE_OFFSET_PX",
    "ArParams",
    "ArShape",
    "ar_descriptor",
    "ar_descriptor_of_contour",
    "ar_descriptor_of_radii",
    "ar_distance",
    "largest_contour",
    "radius_sequence",
    "smoothed_mask",
]


@dataclass(frozen=True)
class ArParams:
    """The descriptor's settings (defaults chosen on the synthetic set, ``shapes.py``)."""

    n_samples: int = 32
    """N: boundary samples at equal arc length (8 per side of a square)."""
    order: int = 6
    """p: AR order: the lags reach 6/32 of the perimeter (more than half a triangle's side),
    so the coefficients see how many lobes the radius has, not only how smooth it is."""
    smoothing: float = 0.5
    """Gaussian low-pass of the boundary before sampling, sigma in spacings of the N
    samples: removes the pixel staircase, keeps the corners."""
    ridge: float = 0.1
    """Diagonal loading of the normal equations relative to sigma_x^2."""
    noise_px: float = 0.3
    """Digitisation noise of a binary boundary (1/sqrt(12) px), loaded on the diagonal too,
    so a circle's coefficients come out ~0 instead of fitting pixel noise."""
    spread_floor: float = 0.02
    """sigma_x below this (relative to the mean radius) counts as round."""
    spread_weight: float = 1.5
    """w_s: weight of the log spread term against the coefficients."""
    residual_weight: float = 1.0
    """w_e: weight of the log residual ratio term."""
    oversample: int = 8
    """The boundary is sampled at N * oversample points and the fit takes every phase of
    the N-sample sequence at once (lags of ``oversample`` fine samples): where the boundary
    starts then matters to 1 / (N * oversample) of its length only."""

    def __post_init__(self) -> None:
        if self.n_samples < 4 * self.order or self.order < 1 or self.oversample < 1:
            raise ValueError(
                f"need order >= 1, n_samples >= 4 * order and oversample >= 1, got "
                f"order={self.order}, n_samples={self.n_samples}, oversample={self.oversample}"
            )


@dataclass(frozen=True)
class ArShape:
    """A region's AR descriptor."""

    features: FloatArray
    """(p + 2,) the vector distances are taken on (module docstring)."""
    coefficients: FloatArray
    """(p,) theta_1 .. theta_p."""
    radius_spread: float
    """sigma_x: std of r / mean(r)."""
    residual_ratio: float
    """sigma_e^2 / sigma_x^2 of the fit, in (0, 1]."""
    mean_radius_px: float
    """mean(r) in pixels (the scale divided out; use it for size where a scale is known)."""
    centre_px: FloatArray
    """(2,) centre of gravity the radii are measured from (x, y)."""
    radii: FloatArray
    """(N * oversample,) the normalised radius sequence r(k) / mean(r)."""


MASK_EDGE_OFFSET_PX = 0.5
"""A mask's contour (pixel centres of its edge pixels) lies this far inside the edge."""


def largest_contour(mask: npt.ArrayLike) -> FloatArray:
    """The outer boundary (M, 2) (x, y, pixel centres) of the largest region of ``mask``
    (H, W) (non-zero = inside); ShapeError if it has none."""
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ShapeError(f"a mask must be (H, W), got shape {m.shape}")
    cs, _ = cv2.findContours((m != 0).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not cs:
        raise ShapeError("the mask is empty: no region to describe")
    c = max(cs, key=cv2.contourArea)
    return np.asarray(c[:, 0, :], dtype=np.float64)


def _resample(z: npt.NDArray[np.complex128], m: int) -> npt.NDArray[np.complex128]:
    """``m`` points at equal arc length along the closed curve ``z`` (K,), from z[0]."""
    zc = np.append(z, z[0])
    s = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(zc)))])
    t = np.arange(m) * (s[-1] / m)
    return np.interp(t, s, zc.real) + 1j * np.interp(t, s, zc.imag)


def radius_sequence(
    contour_px: npt.ArrayLike,
    centre_px: npt.ArrayLike,
    params: ArParams = ArParams(),
    outward_px: float = 0.0,
) -> FloatArray:
    """Radii (N * oversample,) in pixels from ``centre_px`` (2,) to the closed boundary
    ``contour_px`` (M, 2), low-passed and sampled at equal arc lengths from the contour's
    first point: sample k * oversample + i is phase i of the N-sample sequence. The
    low-passed boundary is moved ``outward_px`` along its outward normal first (a binary
    mask's contour runs through the centres of its edge pixels, half a pixel inside the
    region's true edge)."""
    c = np.asarray(contour_px, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 2 or len(c) < 8:
        raise ShapeError(f"a boundary needs (M >= 8, 2) points, got shape {c.shape}")
    n = params.n_samples
    m = n * params.oversample
    z = c[:, 0] + 1j * c[:, 1]
    fine = _resample(z, max(len(z), m))
    if not np.abs(fine - fine[0]).max() > 1.0:
        raise ShapeError("the boundary is degenerate (all its points within 1 px)")
    # circular Gaussian low-pass in the frequency domain: the closed curve stays closed
    f = np.fft.fftfreq(len(fine))
    sigma = params.smoothing * len(fine) / n
    mean = fine.mean()
    smooth = np.fft.ifft(np.fft.fft(fine - mean) * np.exp(-2.0 * (np.pi * sigma * f) ** 2)) + mean
    if outward_px:
        tangent = np.roll(smooth, -1) - np.roll(smooth, 1)
        tangent /= np.maximum(np.abs(tangent), 1e-12)
        area2 = float(np.sum((np.conj(smooth) * np.roll(smooth, -1)).imag))
        # counter-clockwise (positive area in x, y): the outward normal is the tangent
        # turned by -90 degrees
        smooth = smooth + outward_px * tangent * (-1j if area2 > 0 else 1j)
    pts = _resample(smooth, m)
    cx, cy = (float(v) for v in np.asarray(centre_px, dtype=np.float64).reshape(2))
    return np.asarray(np.abs(pts - complex(cx, cy)), dtype=np.float64)


def _fit(x: FloatArray, order: int, step: int, loading: float) -> tuple[FloatArray, float]:
    """Circular AR(order) least squares of x (L,) at lags of ``step`` samples (every phase
    of the decimated sequence at once), with ``loading`` (per equation) on the diagonal:
    (theta (order,), residual variance)."""
    n = len(x)
    X = np.column_stack([np.roll(x, (j + 1) * step) for j in range(order)])
    theta = np.linalg.solve(X.T @ X + n * loading * np.eye(order), X.T @ x)
    e = x - X @ theta
    return np.asarray(theta, dtype=np.float64), float(np.mean(e * e))


def ar_descriptor_of_radii(
    radii_px: npt.ArrayLike, centre_px: npt.ArrayLike, params: ArParams = ArParams()
) -> ArShape:
    """The descriptor of a radius sequence (N,) in pixels (:func:`radius_sequence`) measured
    from ``centre_px`` (2,). A cyclic shift or a reversal of the sequence gives the same
    descriptor exactly (module docstring)."""
    r = np.asarray(radii_px, dtype=np.float64).reshape(-1)
    step, rest = divmod(len(r), params.n_samples)
    if step < 1 or rest:
        raise ShapeError(
            f"{len(r)} radii: need a multiple of n_samples = {params.n_samples} "
            "(radius_sequence gives n_samples * oversample)"
        )
    r_mean = float(r.mean())
    if not r_mean > 1.0:
        raise ShapeError(f"the region is too small to describe (mean radius {r_mean:.2f} px)")
    x = r / r_mean - 1.0
    var_x = float(np.mean(x * x))
    var_n = (params.noise_px / r_mean) ** 2
    theta, var_e = _fit(x, params.order, step, params.ridge * var_x + var_n)
    # a perfect circle has nothing to predict
    ratio = 1.0 if var_x <= 0.0 else min(max(var_e / var_x, 1e-12), 1.0)
    feats = np.concatenate([
        theta,
        [params.spread_weight * math.log10(math.sqrt(var_x + params.spread_floor**2)),
         params.residual_weight * 0.5 * math.log10(ratio)],
    ])  # fmt: skip
    return ArShape(
        features=frozen(feats),
        coefficients=frozen(theta),
        radius_spread=math.sqrt(var_x),
        residual_ratio=ratio,
        mean_radius_px=r_mean,
        centre_px=frozen(np.asarray(centre_px, dtype=np.float64).reshape(2)),
        radii=frozen(r / r_mean),
    )


def ar_descriptor_of_contour(
    contour_px: npt.ArrayLike,
    centre_px: npt.ArrayLike,
    params: ArParams = ArParams(),
    outward_px: float = 0.0,
) -> ArShape:
    """The descriptor of the boundary ``contour_px`` (M, 2) about ``centre_px`` (2,) (the
    region's centre of gravity: ``ar_shape`` takes it from the mask's moments), the boundary
    moved ``outward_px`` outwards first (:func:`radius_sequence`)."""
    r = radius_sequence(contour_px, centre_px, params, outward_px)
    return ar_descriptor_of_radii(r, centre_px, params)


def ar_descriptor(mask: npt.ArrayLike, params: ArParams = ArParams()) -> ArShape:
    """The descriptor of the largest region of ``mask`` (H, W) (non-zero = inside), radii
    from the centre of gravity of that region's filled outline to its edge (the contour
    moved out by ``MASK_EDGE_OFFSET_PX``)."""
    contour = largest_contour(mask)
    c = contour.astype(np.int32).reshape(-1, 1, 2)
    x, y, w, h = cv2.boundingRect(c)
    filled = np.zeros((h, w), np.uint8)
    cv2.drawContours(filled, [c], -1, 1, cv2.FILLED, offset=(-x, -y))
    mom = cv2.moments(filled, binaryImage=True)
    if mom["m00"] <= 0.0:
        raise ShapeError("the region has no area")
    centre = np.array([x + mom["m10"] / mom["m00"], y + mom["m01"] / mom["m00"]])
    return ar_descriptor_of_contour(contour, centre, params, MASK_EDGE_OFFSET_PX)


def ar_distance(a: ArShape, b: ArShape) -> float:
    """Euclidean distance of two descriptors' feature vectors (same ``ArParams``)."""
    if a.features.shape != b.features.shape:
        raise ShapeError(
            f"descriptors of different orders cannot be compared: {a.features.shape} vs "
            f"{b.features.shape}; describe both with the same ArParams"
        )
    return float(np.linalg.norm(a.features - b.features))


def smoothed_mask(mask: npt.ArrayLike, sigma_px: float) -> npt.NDArray[np.uint8]:
    """(H + 2 m, W + 2 m) uint8: ``mask`` (H, W) padded by m = ceil(3 sigma) and cut at half
    of its Gaussian blur of ``sigma_px``: straight edges stay, corners round and features
    thinner than ~2 sigma (residue along a finger) vanish.

    Two images of one shape at different resolutions (the peg seen at ~0.6 mm/px, a hole
    rectified from an oblique view that resolves only ~1.7 mm/px across the plate) differ in
    how round their corners come out, and the descriptor sees that; the same smoothing in
    metres (sigma_px = sigma_m / scale) makes them comparable."""
    m = (np.asarray(mask) != 0).astype(np.float32)
    if not sigma_px > 0.0:
        return m.astype(np.uint8)
    pad = math.ceil(3.0 * sigma_px)
    m = np.pad(m, pad)
    return (cv2.GaussianBlur(m, (0, 0), float(sigma_px)) > 0.5).astype(np.uint8)
