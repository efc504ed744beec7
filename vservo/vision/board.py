"""The board's holes from one monochrome image: the plate rectified by itself, each hole
described like a peg (Section 7's AR descriptor).

The head has panned, tilted and zoomed for the board, so no calibrated projection holds:
the plate's top face, a rectangle of known size (the fixture's drawing), gives the
homography onto a metric top view instead.

1. *Plate.* The plate is darker than the grained table and far wider than anything else
   in the image (the arm, the stand, shadows on the table): the band of image rows where
   the dark region runs widest is the plate's top and front faces (:func:`_plate_band`).
2. *Edges.* Each edge of the top face is the straight line along which the gradient's
   80 % quantile is largest (an edge all along the line beats the hole rows, whose edges cover
   part of it only); the far edge is the first such line from the top, the near edge (top
   face over the front face, the weakest step) the first one below the hole rows. Each is
   refined on sub-pixel gradient peaks across it (two passes, outliers dropped) and the
   corners are the lines' intersections.
3. *Top view.* Plate frame: origin at the plate centre, x along the short edges towards
   the image bottom (the camera), y along the long edges towards the image right, metres.
   The rectified image (bilinear) has rows along x and columns along y, ``m_per_px`` a
   pixel, the plate filling it: pixel (col, row) centre is at y = (col + 0.5) s - Y / 2,
   x = (row + 0.5) s - X / 2.
4. *Holes.* Dark relative to the local plate (the grey over its morphological closing, so
   a shadow on the plate is no hole), Otsu; then each hole is re-thresholded at the
   local mid-level between its own inside and the plate around it (a symmetric blur
   keeps the edge there, lit or shadowed, even where a shadow's edge crosses the hole).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from vservo.vision.ar_shape import ArShape, ar_descriptor
from vservo.vision.errors import VisionError
from vservo.vs.arrays import FloatArray, frozen

__all__ = ["BoardHoles", "BoardNotFoundError", "BoardParams", "HoleView", "board_holes",
           "find_plate", "plate_frame_of_rectified"]  # fmt: skip


class BoardNotFoundError(VisionError):
    """The plate's top face is not (wholly) in the image or its edges cannot be told."""


@dataclass(frozen=True)
class BoardParams:
    """What the analysis knows and is set to."""

    plate_size_m: tuple[float, float]
    """(x, y) edge lengths of the plate's top face (the short edges run towards the camera)."""
    m_per_px: float = 0.0005
    """Scale of the rectified view: about the camera's own across the plate at the board
    view (0.65 mm/px along y, 1.7 mm/px along x). Finer pixels claim a precision the image
    lacks, and the descriptor's digitisation-noise loading is set in pixels: at 0.25 mm/px
    a circle's 0.4 % out-of-round is fitted as shape and the two circles' descriptors stray
    from their true ones more than their sizes differ."""
    min_hole_area_m2: float = 1e-4
    """Smaller dark spots are noise or dirt, not holes."""
    background_kernel_m: float = 0.051
    """Closing kernel of the plate's local brightness: wider than any hole is thick."""


@dataclass(frozen=True)
class HoleView:
    """One hole in the rectified view."""

    mask: npt.NDArray[np.bool_]
    """(h, w) the hole inside ``bbox_px`` of the rectified image."""
    bbox_px: tuple[int, int, int, int]
    """(x, y, w, h) in the rectified image."""
    shape: ArShape
    """Its descriptor (``shape.centre_px`` in ``mask`` coordinates)."""
    mean_radius_m: float
    area_m2: float
    centre_plate_m: FloatArray
    """(2,) centre of area (x, y) in the plate frame."""
    centre_rectified_px: FloatArray
    """(2,) the same in the rectified image (col, row)."""
    centre_px: FloatArray
    """(2,) the same in the camera image (x, y), through the inverse homography."""


@dataclass(frozen=True)
class BoardHoles:
    """Every hole of the plate, ordered by the plate frame's x, then y."""

    holes: tuple[HoleView, ...]
    plate_corners_px: FloatArray
    """(4, 2) top-face corners in the image: plate (-x, -y), (-x, +y), (+x, +y), (+x, -y)
    (far left, far right, near right, near left)."""
    homography: FloatArray
    """(3, 3) camera image (x, y, 1) -> rectified image (col, row, 1)."""
    m_per_px: float
    rectified: npt.NDArray[np.uint8]
    """(round(X / s), round(Y / s)) the plate's top view."""


def _err(why: str) -> BoardNotFoundError:
    return BoardNotFoundError(
        f"the board plate was not found: {why}; point the head at the board (the cell's board "
        "view) so that the whole plate is in the image, with margin, and well lit"
    )


def _check_image(gray: npt.ArrayLike) -> npt.NDArray[np.uint8]:
    g = np.asarray(gray)
    if g.ndim != 2 or g.dtype != np.uint8:
        raise VisionError(f"the board image must be (H, W) uint8 grey, got {g.shape} {g.dtype}")
    return g


def _longest_runs(dark: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.intp], ...]:
    """Per row of ``dark`` (H, W): (length, first col, last col) of its longest run."""
    c = np.cumsum(dark, axis=1, dtype=np.int32)
    run = c - np.maximum.accumulate(np.where(dark, 0, c), axis=1)
    end = np.argmax(run, axis=1)
    length = run[np.arange(len(run)), end]
    return length, end - length + 1, end


def _band(dark: npt.NDArray[np.bool_]) -> tuple[int, int, int, int, int] | None:
    """(area, top, bottom, left, right) of the rows whose longest dark run is >= 60 % of
    the longest, around it; None if that band touches the image border."""
    h, w = dark.shape
    runs, first, last = _longest_runs(dark)
    vmax = int(np.argmax(runs))
    if runs[vmax] < 0.25 * w:
        return None
    ok = runs >= 0.6 * runs[vmax]
    top = bot = vmax
    while top > 0 and ok[top - 1]:
        top -= 1
    while bot < h - 1 and ok[bot + 1]:
        bot += 1
    left, right = int(first[top : bot + 1].min()), int(last[top : bot + 1].max())
    if top <= 1 or bot >= h - 2 or left <= 1 or right >= w - 2 or bot - top < 12:
        return None
    return int(runs[top : bot + 1].sum()), top, bot, left, right


def _plate_band(g: npt.NDArray[np.float32]) -> tuple[int, int, int, int]:
    """(top row, bottom row, left col, right col) of the plate's faces.

    The plate is darker than the table around it, but how much depends on the light (a
    bright light saturates the table): every grey level between the 5th and the 95th
    percentile is tried as the threshold, and the band of rows where the dark region runs
    widest (>= 60 % of its widest run) that covers the most pixels without touching the
    image border is the plate (a lower threshold loses the top face, a higher one runs
    into the table)."""
    best: tuple[int, int, int, int, int] | None = None
    half = cv2.resize(g, (g.shape[1] // 2, g.shape[0] // 2), interpolation=cv2.INTER_AREA)
    bridge = np.ones((1, 9), np.uint8)  # over the holes' edges, lighter at their blur
    for t in np.unique(np.percentile(half, np.linspace(5, 95, 31)).round()):
        dark = cv2.morphologyEx((half < t).astype(np.uint8), cv2.MORPH_CLOSE, bridge) > 0
        b = _band(dark)
        if b is not None and (best is None or b[0] > best[0]):
            best = b
    if best is None:
        raise _err("no dark band as wide as a quarter of the image lies wholly inside it")
    return 2 * best[1], 2 * best[2] + 1, 2 * best[3], 2 * best[4] + 1  # full-size rows, cols


LINE_QUANTILE = 0.2
"""An edge's score is this quantile of the gradient along it: high only where at least 80 %
of the line is edge (a plate edge all along; a row of holes covers ~60 % at most)."""


def _line_scores(grad: npt.NDArray[np.float32], a0: float, a1: float, centres: FloatArray,
                 slopes: FloatArray, along_rows: bool) -> FloatArray:
    """(len(centres), len(slopes)) the LINE_QUANTILE of ``grad`` (H, W) along the lines
    b = c + s (a - a_mid), a in [a0, a1]: a the column, b the row if ``along_rows``, else
    the reverse."""
    a = np.linspace(a0, a1, 64)
    b = centres[:, None, None] + slopes[None, :, None] * (a - 0.5 * (a0 + a1))[None, None, :]
    h, w = grad.shape
    bi = np.clip(np.rint(b).astype(int), 0, (h if along_rows else w) - 1)
    ai = np.clip(np.rint(a).astype(int), 0, (w if along_rows else h) - 1)
    vals = grad[bi, ai[None, None, :]] if along_rows else grad[ai[None, None, :], bi]
    k = int(LINE_QUANTILE * (len(a) - 1))
    return np.asarray(np.partition(vals, k, axis=2)[..., k], dtype=np.float64)


def _best(scores: FloatArray, centres: FloatArray, slopes: FloatArray) -> tuple[float, float]:
    i, j = np.unravel_index(int(np.argmax(scores)), scores.shape)
    return float(centres[i]), float(slopes[j])


def _refine(g: npt.NDArray[np.float32], p0: FloatArray, p1: FloatArray) -> FloatArray:
    """(3,) line (a, b, c), a x + b y + c = 0 with (a, b) a unit normal, through the
    sub-pixel gradient peaks across the segment p0-p1 (its middle 80 %), outliers out."""
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    n = np.array([-d[1], d[0]])
    t = np.linspace(0.1, 0.9, max(int(np.linalg.norm(p1 - p0) / 2), 8))
    base = p0[None, :] + t[:, None] * (p1 - p0)[None, :]
    offs = np.arange(-5.0, 5.01, 0.5)
    pts = base[:, None, :] + offs[None, :, None] * n[None, None, :]
    prof = cv2.remap(g, pts[..., 0].astype(np.float32), pts[..., 1].astype(np.float32),
                     cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    der = np.abs(np.gradient(prof, axis=1))
    k = np.clip(np.argmax(der, axis=1), 1, len(offs) - 2)
    r = np.arange(len(k))
    ym, y0, yp = der[r, k - 1], der[r, k], der[r, k + 1]
    den = ym - 2 * y0 + yp
    sub = np.where(np.abs(den) > 1e-9, 0.5 * (ym - yp) / np.where(den == 0, 1, den), 0.0)
    q = base + ((offs[k] + 0.5 * sub) * n[None, :].T).T
    keep = np.ones(len(q), bool)
    for _ in range(3):
        c = q[keep].mean(axis=0)
        _, _, vt = np.linalg.svd(q[keep] - c, full_matrices=False)
        nn = vt[1]
        res = np.abs((q - c) @ nn)
        keep = res < max(1.0, 2.5 * float(np.median(res[keep])))
    return np.array([nn[0], nn[1], -float(nn @ c)])


def find_plate(gray: npt.ArrayLike) -> FloatArray:
    """(4, 2) the plate top face's corners in the image (x, y): far left, far right, near
    right, near left (see :class:`BoardHoles`). BoardNotFoundError if it is not in view."""
    g = np.asarray(cv2.GaussianBlur(_check_image(gray).astype(np.float32), (0, 0), 1.0),
                   dtype=np.float32)
    top, bot, left, right = _plate_band(g)
    gy = np.abs(np.asarray(cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3), dtype=np.float32))
    gx = np.abs(np.asarray(cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3), dtype=np.float32))
    bh, bw = bot - top, right - left
    a0, a1 = left + 0.2 * bw, right - 0.2 * bw
    slopes = np.linspace(-0.15, 0.15, 31)
    rows = np.arange(top - 6.0, bot + 6.0)
    prof = _line_scores(gy, a0, a1, rows, slopes, along_rows=True)
    best = prof.max(axis=1)
    far_i = int(np.argmax(np.where(rows <= top + 0.3 * bh, best, -1.0)))
    # near edge: the first clear peak below the hole rows (the front face's bottom edge,
    # often stronger, lies further down)
    floor = max(0.12 * best[far_i], 6.0 * float(np.median(best)))
    cand = [i for i in range(far_i + int(0.3 * bh), len(rows) - 1)
            if best[i] >= floor and best[i] >= best[i - 1] and best[i] >= best[i + 1]]  # fmt: skip
    if not cand:
        raise _err("no near edge of the top face (the step onto the plate's front face)")
    near_i = cand[0]
    fv, fs = rows[far_i], slopes[int(np.argmax(prof[far_i]))]
    nv, ns = rows[near_i], slopes[int(np.argmax(prof[near_i]))]
    am = 0.5 * (a0 + a1)
    far = _refine(g, np.array([a0, fv + fs * (a0 - am)]), np.array([a1, fv + fs * (a1 - am)]))
    near = _refine(g, np.array([a0, nv + ns * (a0 - am)]), np.array([a1, nv + ns * (a1 - am)]))
    # the side edges, between the far and the near edge (x = c + s (y - y_mid))
    y0, y1 = fv + 0.15 * (nv - fv), nv - 0.15 * (nv - fv)
    sides = []
    # the band's ends are the plate's outermost columns: each side edge's middle lies on
    # them (seen square on) or inside (slanted by the perspective)
    for lo, hi in ((left - 20.0, left + 0.25 * bw), (right - 0.25 * bw, right + 20.0)):
        cs = np.arange(lo, hi)
        ss = np.linspace(-1.2, 1.2, 49)
        c, s = _best(_line_scores(gx, y0, y1, cs, ss, along_rows=False), cs, ss)
        ym = 0.5 * (y0 + y1)
        sides.append(_refine(g, np.array([c + s * (y0 - ym), y0]),
                             np.array([c + s * (y1 - ym), y1])))  # fmt: skip
    lft, rgt = sides
    corners = []
    for l1, l2 in ((far, lft), (far, rgt), (near, rgt), (near, lft)):
        p = np.cross(l1, l2)
        if abs(p[2]) < 1e-9:
            raise _err("two of the top face's edges are parallel")
        corners.append(p[:2] / p[2])
    c4 = np.array(corners)
    if cv2.contourArea(c4.astype(np.float32)) < 0.25 * bh * bw or not cv2.isContourConvex(
        c4.astype(np.float32)
    ):
        raise _err(f"the edges found do not bound a convex top face (corners {c4.round(1)})")
    return frozen(c4)


def _local_mean(img: npt.NDArray[np.float32], where: npt.NDArray[np.bool_],
                sigma_px: float) -> npt.NDArray[np.float32]:
    """(H, W) Gaussian-weighted mean of ``img`` over the pixels ``where`` (H, W) only."""
    w = where.astype(np.float32)
    num = cv2.GaussianBlur(img * w, (0, 0), sigma_px, borderType=cv2.BORDER_REPLICATE)
    den = cv2.GaussianBlur(w, (0, 0), sigma_px, borderType=cv2.BORDER_REPLICATE)
    fallback = float(img[where].mean())  # far from any such pixel: their plain mean
    return np.where(den > 1e-3, num / np.maximum(den, 1e-3), fallback).astype(np.float32)


def _holes(rect: npt.NDArray[np.float32], p: BoardParams) -> list[tuple[npt.NDArray[np.bool_],
                                                                         tuple[int, ...]]]:
    """(mask, bbox (x, y, w, h)) of every hole of the rectified plate ``rect`` (H, W)."""
    s = p.m_per_px
    h, w = rect.shape
    f = max(1, round(0.001 / s))  # the background at 1 mm per pixel: fast, smooth enough
    small = cv2.resize(rect, (w // f, h // f), interpolation=cv2.INTER_AREA)
    k = int(p.background_kernel_m / (s * f)) | 1
    bg = cv2.morphologyEx(small, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8),
                          borderType=cv2.BORDER_REPLICATE)  # fmt: skip
    bg = cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR)
    ratio = np.clip(rect / np.maximum(bg, 1.0), 0.0, 1.0)
    r8 = (ratio * 255).astype(np.uint8)
    e = int(0.005 / s)  # Otsu off the plate's outer 5 mm (a corner's error may show table)
    thr, _ = cv2.threshold(r8[e:-e, e:-e], 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    dark = (r8 < thr).astype(np.uint8)
    dark = np.asarray(cv2.morphologyEx(dark, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8)), np.uint8)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(dark, connectivity=8)
    out: list[tuple[npt.NDArray[np.bool_], tuple[int, ...]]] = []
    ring_in, ring_out, sigma = int(0.002 / s), int(0.005 / s), 0.003 / s
    for i in range(1, n):
        x, y, bw, bh, area = (int(v) for v in stats[i])
        if area * s * s < p.min_hole_area_m2 or x == 0 or y == 0 or x + bw >= w or y + bh >= h:
            continue  # noise, or table beyond an edge
        m = ring_out + 2
        x0, y0, x1, y1 = max(x - m, 0), max(y - m, 0), min(x + bw + m, w), min(y + bh + m, h)
        sub, blob = rect[y0:y1, x0:x1], (lab[y0:y1, x0:x1] == i).astype(np.uint8)
        inner = cv2.erode(blob, np.ones((2 * ring_in + 1,) * 2, np.uint8))
        near = cv2.dilate(blob, np.ones((2 * ring_in + 1,) * 2, np.uint8))
        far = cv2.dilate(blob, np.ones((2 * ring_out + 1,) * 2, np.uint8))
        if not inner.any():
            continue
        # the edge of a symmetric blur is at the mid-level of the two sides' own greys,
        # taken locally (normalised convolution): a shadow edge may cross the hole
        mid = 0.5 * (_local_mean(sub, near == 0, sigma) + _local_mean(sub, inner > 0, sigma))
        cand = ((sub < mid) & (far > 0)).astype(np.uint8)
        cand = np.asarray(cv2.morphologyEx(cand, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)),
                          np.uint8)
        nl, lab2 = cv2.connectedComponents(cand, connectivity=8)
        overlap = np.bincount(lab2[inner > 0], minlength=nl)
        overlap[0] = 0
        hole = (lab2 == int(np.argmax(overlap))).astype(np.uint8)
        cs, _ = cv2.findContours(hole, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        filled = np.zeros_like(hole)
        cv2.drawContours(filled, cs, -1, 1, cv2.FILLED)  # no specks of plate inside
        out.append((filled.astype(bool), (x0, y0, x1 - x0, y1 - y0)))
    return out


def board_holes(gray: npt.ArrayLike, params: BoardParams) -> BoardHoles:
    """Find the plate in ``gray`` (H, W) uint8, rectify it and describe each hole.

    Raises BoardNotFoundError (a VisionError) when the plate is not in view, VisionError
    when the plate shows no hole."""
    g = _check_image(gray)
    s = float(params.m_per_px)
    X, Y = params.plate_size_m
    if not (s > 0 and X > 0 and Y > 0):
        raise VisionError(f"need a positive scale and plate size, got {s}, {(X, Y)}")
    corners = np.asarray(find_plate(g), dtype=np.float64)
    rows, cols = round(X / s), round(Y / s)
    dst = np.array([[-0.5, -0.5], [cols - 0.5, -0.5], [cols - 0.5, rows - 0.5],
                    [-0.5, rows - 0.5]], np.float32)  # fmt: skip
    H = cv2.getPerspectiveTransform(corners.astype(np.float32), dst).astype(np.float64)
    rect = np.asarray(cv2.warpPerspective(g.astype(np.float32), H, (cols, rows),
                                          flags=cv2.INTER_LINEAR,
                                          borderMode=cv2.BORDER_REPLICATE), dtype=np.float32)
    Hinv = np.linalg.inv(H)
    views = []
    for mask, (x0, y0, _, _) in _holes(rect, params):
        shape = ar_descriptor(mask)
        c_rect = shape.centre_px + np.array([x0, y0], dtype=np.float64)
        plate = plate_frame_of_rectified(c_rect, params)[0]
        img = Hinv @ np.array([c_rect[0], c_rect[1], 1.0])
        views.append(HoleView(
            mask=mask, bbox_px=(x0, y0, mask.shape[1], mask.shape[0]), shape=shape,
            mean_radius_m=shape.mean_radius_px * s, area_m2=float(mask.sum()) * s * s,
            centre_plate_m=frozen(plate), centre_rectified_px=frozen(c_rect),
            centre_px=frozen(img[:2] / img[2]),
        ))  # fmt: skip
    if not views:
        raise VisionError("the board plate was found but shows no hole; light it better or "
                          "check that the plate's holes face the camera")  # fmt: skip
    views.sort(key=lambda v: (round(float(v.centre_plate_m[0]) / 0.02), v.centre_plate_m[1]))
    return BoardHoles(
        holes=tuple(views), plate_corners_px=frozen(corners), homography=frozen(H),
        m_per_px=s, rectified=np.clip(np.rint(rect), 0, 255).astype(np.uint8),
    )  # fmt: skip


def plate_frame_of_rectified(col_row_px: npt.ArrayLike, params: BoardParams) -> FloatArray:
    """(N, 2) plate-frame (x, y) metres of rectified pixels (N, 2) (col, row)."""
    q = np.atleast_2d(np.asarray(col_row_px, dtype=np.float64))
    X, Y = params.plate_size_m
    s = params.m_per_px
    return np.column_stack([(q[:, 1] + 0.5) * s - X / 2, (q[:, 0] + 0.5) * s - Y / 2])

