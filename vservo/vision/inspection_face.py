"""The held object's silhouette and its face in the inspection view (Section 7, Fig. 8(d)).

The silhouette is what differs from the predicted image without the object (the moved hand
pattern over the background): the component of the changed pixels between the fingers
(:func:`select`), grown to where a pixel is nearer the object's grey than the prediction
(:func:`silhouette`).

In a real grip the object's axis is never exactly on the line of sight (the arm's kinematic
error, the object turning in the jaws under its weight): a tilt beyond r / D (~0.7 deg for a
15 mm radius at 1.3 m) shows a side wall as a crescent beside the face, and the silhouette
holds it. The face is the part of the silhouette that faces the camera: flat and, under the
headlight, evenly lit, one homogeneous grey, while the walls at grazing angles are darker
or brighter (:func:`face`):

1. the face's grey and noise: the mode of the silhouette's core and the clipped spread of
   the pixels around it (the face's own noise: the sensor's shot noise depends on the grey);
2. the homogeneous part: the component of the pixels within ``NOISE_FACTOR`` of that noise
   of the grey that holds the core, opened by a small disc (lines of the face's grey along
   the fingers' edges go; a strip of face over a finger's edge stays: it is broad there);
3. of these, the certain face: what no prediction within a pixel explains (a finger's edge
   matched a fraction of a pixel off differs along it in every grey its edge passes through);
4. the face's convex hull (the cell's objects are convex) from what is broad in the certain
   face (opened by a disc of radius 4: the object's shadow in a band along a finger, of the
   face's grey, is narrow) and the narrow certain parts whose mean grey is the face's (the
   face is flat and evenly lit; a shadow band follows the background's shading): the
   homogeneous pixels inside it are face -- also where the prediction has the face's grey
   and a pixel alone cannot tell face from background;
5. the outline: a pixel next to that face belongs to it when its grey is less than half-way
   from the face's grey to the most different grey beside it (3 x 3, same side), so the
   outline stays where a pixel is more than half face -- against the background, a wall or
   a finger edge the face hides (the face is nearer the camera than the fingers).

Limits, on the synthetic cell (5 pegs x 4 tilted holds x 3 lights: 4 of 60 fail, at 1.5):
a saturated face on a saturated background (the yellow cuboid) has no edge there to find,
and the object's shadow along a finger, of the face's grey and as wide as the hull's
opening, can join the face.

Holes (a mark, a highlight) are filled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from vservo.vision.inspection_match import hand_frame
from vservo.vs.arrays import BoolArray, FloatArray

__all__ = ["NOISE_FACTOR", "SMOOTH_PX", "Face", "face", "open3", "select", "silhouette",
           "smoothed_noise", "threshold", "zone"]  # fmt: skip

F32 = npt.NDArray[np.float32]
U8 = npt.NDArray[np.uint8]
NOISE_FACTOR = 6.0
"""A pixel changed when it differs by more than this many noise standard deviations."""
SMOOTH_PX = 1.0
"""Gaussian sigma (px) of the smoothing before the silhouette's pixels are decided."""
_OPEN_PX = 2
"""Radius of the disc the certain face is opened with: lines up to 4 px wide go."""
_HULL_OPEN_PX = 4
"""Radius of the disc the certain face is opened with before its convex hull is taken."""
_PAD_PX = 8


def _ellipse(r: int) -> npt.NDArray[np.uint8]:
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return np.asarray(k, np.uint8)


def _smooth(img: F32) -> F32:
    return np.asarray(cv2.GaussianBlur(img, (0, 0), SMOOTH_PX), np.float32)


def smoothed_noise(sigma: float) -> float:
    """The standard deviation of white noise of ``sigma`` after :data:`SMOOTH_PX`."""
    k = cv2.getGaussianKernel(2 * math.ceil(3 * SMOOTH_PX) + 1, SMOOTH_PX)
    return sigma * float(np.sum(k**2))  # the 2-D kernel's sqrt(sum of squares)


def _noise_grey(diff: F32) -> float:
    """Robust standard deviation (MAD) of a difference image: the scene that did not change
    covers most of it."""
    d = diff[::2, ::2].ravel()
    d = d - np.median(d)
    # the MAD of integer differences is an integer: start from it, then clip at 3 sigma
    # and take the spread of what is left (a clipped normal keeps 98.7 % of its sigma)
    s = max(1.4826 * float(np.median(np.abs(d))), 0.5)
    for _ in range(3):
        s = max(float(np.std(d[np.abs(d) < 3 * s])) / 0.9866, 0.3)
    return s


def threshold(view: U8, background: U8) -> tuple[F32, float, float]:
    diff = view.astype(np.float32) - background.astype(np.float32)
    sigma = _noise_grey(diff)
    return diff, sigma, max(NOISE_FACTOR * sigma, 3.0)  # 3: quantisation of clean images


def open3(mask: BoolArray) -> BoolArray:
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, k) > 0


def zone(shape: tuple[int, int], tip_px: FloatArray, direction_rad: float, gap_px: float,
         palm_along_px: float) -> BoolArray:
    """Between the fingers' inner edges, from the palm's edge to half a gap below the tips."""
    along, across = hand_frame(shape, tip_px, direction_rad)
    return np.asarray((along > palm_along_px) & (along < gap_px / 2)
                      & (np.abs(across) < gap_px / 2))  # fmt: skip


def select(changed: BoolArray, zone: BoolArray, need_px: float) -> BoolArray | None:
    """The component of ``changed`` with the most pixels in ``zone`` (None: fewer than
    ``need_px``)."""
    n, labels = cv2.connectedComponents(changed.astype(np.uint8), connectivity=8)
    votes = np.bincount(labels[zone], minlength=n)
    votes[0] = 0
    if n < 2 or votes.max() < need_px:
        return None
    return np.asarray(labels == int(np.argmax(votes)))


def silhouette(view: F32, expected: F32, core: BoolArray, allowed: BoolArray,
               sigma: float) -> BoolArray:  # fmt: skip
    """The pixels connected to ``core`` (inside ``allowed`` or near the core) that are
    nearer the object's grey than what the view would show without it. Both images are
    smoothed a little first: that keeps a step edge's half-way point and lets a few grey
    levels of contrast decide where the object is nearly as bright as what it covers."""
    k = _ellipse(1)
    inner = cv2.erode(core.astype(np.uint8), k, iterations=2) > 0
    grey = float(np.median(view[inner if inner.sum() > 20 else core]))
    vs, es = _smooth(view), _smooth(expected)
    d_obj, d_not = np.abs(vs - grey), np.abs(vs - es)
    # not the object either where the view is far from its grey (a shadow, a finger)
    tol = np.maximum(0.5 * np.abs(grey - es), NOISE_FACTOR * sigma * 0.5)
    obj = (d_obj < d_not) & (d_obj < tol)
    near = allowed | (cv2.dilate(core.astype(np.uint8), k, iterations=2) > 0)
    n, labels = cv2.connectedComponents((obj & near).astype(np.uint8), connectivity=4)
    votes = np.bincount(labels[core], minlength=n)
    votes[0] = 0
    return np.asarray(labels == int(np.argmax(votes)))


@dataclass(frozen=True)
class Face:
    mask: BoolArray
    """(H, W) the face, holes filled (empty when no homogeneous part was found)."""
    grey: float
    noise_grey: float
    """The face's own noise (standard deviation, grey levels)."""
    tolerance_grey: float
    ambiguous_px: int
    """Face pixels taken from the hull where the prediction has the face's grey."""


def _face_grey(values: F32) -> tuple[float, float]:
    """Mode and clipped spread of the face's grey levels (the core of the silhouette:
    mostly face, a wall's thin crescent and a few edge pixels besides)."""
    v = values.astype(np.float32)
    lo, hi = float(v.min()), float(v.max())
    nb = max(int(hi - lo) + 1, 1)
    hist = np.bincount(np.clip((v - lo).astype(int), 0, nb - 1), minlength=nb).astype(float)
    hist = np.convolve(hist, np.ones(5) / 5, mode="same")
    g = lo + float(np.argmax(hist)) + 0.5
    s = max(1.4826 * float(np.median(np.abs(v - g))), 0.5)
    for _ in range(4):
        near = v[np.abs(v - g) < 3 * s]
        g = float(np.mean(near))
        s = max(float(np.std(near)) / 0.9866, 0.25)
    return g, s


def face(view: F32, expected: F32, region: BoolArray, diff_noise: float) -> Face:
    """The face within the silhouette ``region`` (H, W) of ``view`` (H, W) against the
    ``expected`` (H, W) image without the object; ``diff_noise`` is the noise of view
    minus background (module docstring)."""
    h, w = region.shape
    ys, xs = np.nonzero(region)
    y0, y1 = max(int(ys.min()) - _PAD_PX, 0), min(int(ys.max()) + _PAD_PX + 1, h)
    x0, x1 = max(int(xs.min()) - _PAD_PX, 0), min(int(xs.max()) + _PAD_PX + 1, w)
    v, e, s = view[y0:y1, x0:x1], expected[y0:y1, x0:x1], region[y0:y1, x0:x1]
    s8 = s.astype(np.uint8)
    core = cv2.erode(s8, _ellipse(2)) > 0
    if core.sum() < 20:
        core = s
    g, sd = _face_grey(v[core])
    tol = max(NOISE_FACTOR * sd, 1.5)  # 1.5: a saturated face has no noise
    homog = np.abs(v - g) <= tol
    vs, es = _smooth(v), _smooth(e)
    thr = NOISE_FACTOR * smoothed_noise(diff_noise)
    differs = np.abs(vs - es) > thr
    # what no prediction within a pixel explains (a finger's edge matched a fraction of a
    # pixel off differs along it, in any grey the edge passes through)
    k3 = np.ones((3, 3), np.uint8)
    unexplained = (vs > cv2.dilate(es, k3) + thr) | (vs < cv2.erode(es, k3) - thr)
    out = np.zeros(region.shape, bool)
    found = select(homog, core, 1.0)
    if found is None:
        return Face(out, g, sd, tol, 0)
    # thin lines of the face's grey (along the fingers' edges) and specks go; a face's
    # strip over a finger's edge stays: it is thin in what differs, not in the face
    homog = cv2.morphologyEx(found.astype(np.uint8), cv2.MORPH_OPEN, _ellipse(_OPEN_PX)) > 0
    certain = homog & unexplained
    # the hull from what is broad in it: a band of the object's shadow on a background
    # of the face's grey is narrow; then back what is certain next to the hull (strips
    # of the face over a finger's edge, a corner)
    broad = cv2.morphologyEx(certain.astype(np.uint8), cv2.MORPH_OPEN, _ellipse(_HULL_OPEN_PX))
    if broad.sum() < 3:
        return Face(out, g, sd, tol, 0)
    basis = broad > 0
    # narrow certain parts away from it join when their mean grey is the face's: the face
    # is flat and evenly lit, a shadow band follows the background's shading
    n, labels = cv2.connectedComponents((certain & ~basis).astype(np.uint8), connectivity=8)
    if n > 1:
        idx = labels.ravel()
        cnt = np.bincount(idx, minlength=n)
        mean = np.bincount(idx, weights=v.ravel(), minlength=n) / np.maximum(cnt, 1)
        ok = (np.abs(mean - g) < sd) & (cnt >= 4)
        ok[0] = False
        basis |= ok[labels]
    hull = np.zeros(certain.shape, np.uint8)
    cv2.fillConvexPoly(hull, cv2.convexHull(cv2.findNonZero(basis.astype(np.uint8))), 1)
    picked = certain & (hull > 0)
    f = homog & (cv2.dilate(hull, k3) > 0)
    ambiguous = int((f & ~picked & ~differs).sum())
    # the outline: a pixel next to the face is face when less than half-way from the
    # face's grey to the most different grey beside it (on its side of the grey)
    ring = (cv2.dilate(f.astype(np.uint8), k3) > 0) & ~f & (differs | (hull > 0) | s)
    other = np.where(v > g, cv2.dilate(v, k3), cv2.erode(v, k3))
    f |= ring & (np.abs(v - g) < 0.5 * np.abs(other - g))
    f = _fill(f)
    out[y0:y1, x0:x1] = f
    return Face(out, g, sd, tol, ambiguous)


def _fill(mask: BoolArray) -> BoolArray:
    """The largest 4-connected component with its holes filled."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=4)
    if n < 2:
        return mask
    big = labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    cnts, _ = cv2.findContours(big.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(filled, cnts, -1, 1, thickness=-1)
    return filled > 0
