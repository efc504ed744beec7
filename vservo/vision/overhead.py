"""Segmentation of the overhead colour image on chroma alone (Section 6).

The overhead camera's :class:`protocol.messages.ColourFrame` carries an (H, W, 3) uint8
image in **RGB** order (``sim_robot.render.StereoRenderer.render_overhead``); OpenCV's own
frames are BGR, so every function takes ``channel_order`` ("rgb" by default).

1. RGB -> YUV (ITU-R 601, OpenCV's 8-bit ``COLOR_RGB2YUV``); U and V are kept, centred at 0.
   On a grey table (R = G = B) U = V = 0 at every light level and in every shadow: a
   shadow or a dimmer scales R, G, B alike and so scales U and V towards 0, never away.
2. The table's chroma is estimated from the image: the mode of the 2D (U, V) histogram (the
   dominant homogeneous colour), refined to the mean of the pixels within 3 sigma of it, with
   sigma (per axis) their RMS distance / sqrt(2), iterated three times from the width of the
   histogram's peak at half its height.
3. A pixel is object when its (U, V) distance from the table's chroma exceeds
   ``k_sigma * sigma`` (6: a table pixel passes it with probability exp(-18)), but never
   less than ``min_threshold`` (3 levels: the 8-bit rounding of R, G, B and of U, V moves
   a grey pixel's chroma by up to ~1.5 levels). A noise-free rendered table has sigma = 0
   and gets the floor; a real camera's chroma noise raises the threshold with it.
4. Morphology: opening (``open_px`` ellipse: isolated pixels, 1 px lines) then closing
   (``close_px``: smooths the boundary, bridges gaps a highlight cuts into it).
5. Outer contours; each region of at least ``min_area_px`` is the filled outline (a
   highlight inside an object leaves no hole), with its polygon (``cv2.approxPolyDP`` at a
   tolerance of ``poly_tolerance`` of the contour's perimeter, at least ``poly_min_px``),
   centre of gravity, area, mean colour of its object pixels, and whether it touches the
   image border (then the object may be cut and its centre wrong).

Objects that touch each other in the image merge into one region.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, TypeVar

import cv2
import numpy as np
import numpy.typing as npt

from vservo.vision.errors import SegmentationError
from vservo.vs.arrays import FloatArray, frozen

__all__ = [
    "ChannelOrder",
    "Region",
    "SegmentParams",
    "Segmentation",
    "TableChroma",
    "estimate_table_chroma",
    "segment_overhead",
    "to_yuv",
]

ChannelOrder = Literal["rgb", "bgr"]
_TO_YUV = {"rgb": cv2.COLOR_RGB2YUV, "bgr": cv2.COLOR_BGR2YUV}
_A = TypeVar("_A", bound=np.ndarray)
_ITERATIONS = 3
_CORE_SIGMAS = 3.0


@dataclass(frozen=True)
class SegmentParams:
    """The segmentation's settings (module docstring, steps 3-5)."""

    k_sigma: float = 6.0
    min_threshold: float = 3.0
    """Chroma levels (8-bit U, V)."""
    min_table_fraction: float = 0.3
    """The table must cover at least this share of the image (else SegmentationError)."""
    open_px: int = 3
    close_px: int = 5
    min_area_px: int = 50
    poly_tolerance: float = 0.015
    """approxPolyDP epsilon as a fraction of the contour perimeter."""
    poly_min_px: float = 1.0


@dataclass(frozen=True)
class TableChroma:
    """The table's colour as the image shows it."""

    uv: FloatArray
    """(2,) U, V of the table (8-bit levels, 0 = grey)."""
    sigma: float
    """Per-axis standard deviation of the table pixels' chroma (levels)."""
    threshold: float
    """Chroma distance beyond which a pixel is object (levels)."""
    fraction: float
    """Share of the image's pixels within ``threshold`` of ``uv``."""


@dataclass(frozen=True)
class Region:
    """One object in the overhead image (pixels: x right, y down, centres at integers)."""

    contour_px: FloatArray
    """(M, 2) outer boundary (x, y)."""
    polygon_px: FloatArray
    """(K, 2) its polygon approximation."""
    centre_px: FloatArray
    """(2,) centre of gravity of the filled region."""
    area_px: float
    bbox_px: tuple[int, int, int, int]
    """(x, y, width, height) of the region."""
    mask: npt.NDArray[np.bool_]
    """(height, width) the filled region inside ``bbox_px``."""
    mean_colour: FloatArray
    """(3,) mean of its object pixels, in the input's channel order."""
    mean_yuv: FloatArray
    """(3,) the same as Y, U, V (U, V centred at 0)."""
    touches_border: bool

    def full_mask(self, shape_hw: tuple[int, int]) -> npt.NDArray[np.bool_]:
        """The region as an (H, W) bool mask of the whole image."""
        out = np.zeros(shape_hw, bool)
        x, y, w, h = self.bbox_px
        out[y : y + h, x : x + w] = self.mask
        return out


@dataclass(frozen=True)
class Segmentation:
    """The regions of one overhead image and what they were cut by."""

    table: TableChroma
    distance: npt.NDArray[np.float32]
    """(H, W) chroma distance of every pixel from the table (levels)."""
    object_mask: npt.NDArray[np.bool_]
    """(H, W) object pixels after the morphology (before filling)."""
    regions: tuple[Region, ...]
    """Largest first."""


def to_yuv(image: npt.ArrayLike, channel_order: ChannelOrder = "rgb") -> npt.NDArray[np.float32]:
    """(H, W, 3) float32 Y, U, V of an (H, W, 3) uint8 image; U, V centred at 0."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise SegmentationError(
            f"the overhead image must be (H, W, 3) uint8, got {img.shape} {img.dtype}"
        )
    if channel_order not in _TO_YUV:
        raise SegmentationError(
            f"unknown channel order {channel_order!r}; valid: {', '.join(_TO_YUV)}"
        )
    yuv = cv2.cvtColor(np.ascontiguousarray(img), _TO_YUV[channel_order]).astype(np.float32)
    yuv[..., 1:] -= 128.0
    return yuv  # type: ignore[no-any-return]


def _histogram_mode(uv: npt.NDArray[np.float32]) -> tuple[FloatArray, float]:
    """Mode (2,) of the (U, V) histogram at 1-level bins, and a first sigma from the area of
    its peak above half height."""
    idx = np.clip(np.rint(uv).astype(np.int32) + 128, 0, 255)
    hist = np.bincount((idx[..., 0] * 256 + idx[..., 1]).ravel(), minlength=256 * 256)
    h = cv2.GaussianBlur(hist.reshape(256, 256).astype(np.float32), (0, 0), 1.0)
    iu, iv = np.unravel_index(int(np.argmax(h)), h.shape)
    _, lab = cv2.connectedComponents((h >= 0.5 * h[iu, iv]).astype(np.uint8))
    half_area = float(np.count_nonzero(lab == lab[iu, iv]))
    # a 2D Gaussian's half height lies at 1.177 sigma; the blur adds one level in quadrature
    sigma = np.sqrt(max(half_area / np.pi / 1.177**2 - 1.0, 0.25))
    return np.array([iu - 128.0, iv - 128.0]), float(sigma)


def estimate_table_chroma(
    uv: npt.ArrayLike, params: SegmentParams = SegmentParams()
) -> tuple[TableChroma, npt.NDArray[np.float32]]:
    """The table's chroma from the (H, W, 2) U, V planes (module docstring, steps 2-3), and
    every pixel's chroma distance (H, W) from it."""
    uv_ = np.asarray(uv, dtype=np.float32)
    if uv_.ndim != 3 or uv_.shape[2] != 2:
        raise SegmentationError(f"chroma planes must be (H, W, 2), got shape {uv_.shape}")
    centre, sigma = _histogram_mode(uv_)
    # the estimate needs no more than every other row and column (a quarter of the pixels)
    u = np.ascontiguousarray(uv_[::2, ::2, 0]).ravel()
    v = np.ascontiguousarray(uv_[::2, ::2, 1]).ravel()
    for _ in range(_ITERATIONS):
        d2 = (u - np.float32(centre[0])) ** 2 + (v - np.float32(centre[1])) ** 2
        core = d2 <= np.float32(max(_CORE_SIGMAS * sigma, 1.5) ** 2)
        uc, vc = u[core], v[core]
        centre = np.array([uc.mean(), vc.mean()], dtype=np.float64)
        sigma = float(np.sqrt(((uc - centre[0]) ** 2 + (vc - centre[1]) ** 2).mean() / 2.0))
    dist = np.asarray(
        cv2.magnitude(
            np.ascontiguousarray(uv_[..., 0]) - np.float32(centre[0]),
            np.ascontiguousarray(uv_[..., 1]) - np.float32(centre[1]),
        ),
        dtype=np.float32,
    )
    threshold = max(params.k_sigma * sigma, params.min_threshold)
    fraction = float(np.mean(dist <= threshold))
    table = TableChroma(uv=frozen(centre), sigma=sigma, threshold=threshold, fraction=fraction)
    return table, dist


def _read_only(a: _A) -> _A:
    a.flags.writeable = False
    return a


def _kernel(size_px: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size_px, size_px))


def segment_overhead(
    image: npt.ArrayLike,
    channel_order: ChannelOrder = "rgb",
    params: SegmentParams = SegmentParams(),
) -> Segmentation:
    """Regions of the objects on the table in an (H, W, 3) uint8 overhead image (module
    docstring); SegmentationError when no colour dominates the image as a table does."""
    img = np.asarray(image)
    yuv = to_yuv(img, channel_order)
    table, dist = estimate_table_chroma(yuv[..., 1:], params)
    if table.fraction < params.min_table_fraction:
        raise SegmentationError(
            f"no homogeneous table: the dominant chroma covers {100 * table.fraction:.0f} % of "
            f"the image, at least {100 * params.min_table_fraction:.0f} % is needed; point the "
            "overhead camera at the table, or clear it"
        )
    raw: np.ndarray = (dist > table.threshold).astype(np.uint8)
    if params.open_px > 1:
        raw = cv2.morphologyEx(raw, cv2.MORPH_OPEN, _kernel(params.open_px))
    if params.close_px > 1:
        raw = cv2.morphologyEx(raw, cv2.MORPH_CLOSE, _kernel(params.close_px))
    contours, _ = cv2.findContours(raw, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    h_img, w_img = raw.shape
    regions: list[Region] = []
    for c in contours:
        x, y, w, h = cv2.boundingRect(c)
        filled = np.zeros((h, w), np.uint8)
        cv2.drawContours(filled, [c], -1, 1, cv2.FILLED, offset=(-x, -y))
        area = float(np.count_nonzero(filled))
        if area < params.min_area_px:
            continue
        mom = cv2.moments(filled, binaryImage=True)
        centre = np.array([x + mom["m10"] / mom["m00"], y + mom["m01"] / mom["m00"]])
        inside = (filled != 0) & (raw[y : y + h, x : x + w] != 0)
        if not inside.any():
            inside = filled != 0
        eps = max(params.poly_min_px, params.poly_tolerance * cv2.arcLength(c, True))
        poly = cv2.approxPolyDP(c, eps, True)[:, 0, :].astype(np.float64)
        regions.append(Region(
            contour_px=frozen(c[:, 0, :].astype(np.float64)),
            polygon_px=frozen(poly),
            centre_px=frozen(centre),
            area_px=area,
            bbox_px=(int(x), int(y), int(w), int(h)),
            mask=_read_only(filled != 0),
            mean_colour=frozen(img[y : y + h, x : x + w][inside].mean(axis=0)),
            mean_yuv=frozen(yuv[y : y + h, x : x + w][inside].mean(axis=0)),
            touches_border=bool(x == 0 or y == 0 or x + w == w_img or y + h == h_img),
        ))  # fmt: skip
    regions.sort(key=lambda r: -r.area_px)
    return Segmentation(
        table=table,
        distance=_read_only(dist),
        object_mask=_read_only(raw != 0),
        regions=tuple(regions),
    )
