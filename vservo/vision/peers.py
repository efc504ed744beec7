"""Peer shape measures on the same masks as the AR descriptor: Hu moments and matchShapes.

* :func:`hu_features` -- the seven Hu invariants of the region (translation, scale and
  rotation invariant; the seventh changes sign under a mirror image), log-scaled as
  ``-sign(h) log10 |h|`` so that their orders of magnitude become comparable; compared by
  Euclidean distance (:func:`hu_distance`), so they slot into
  :func:`~vservo.vision.matching.nearest_hole` as they are.
* :func:`match_shapes_distance` -- OpenCV's ``cv2.matchShapes`` on the two masks, method
  ``CONTOURS_MATCH_I1`` by default (sum over i of |1/m_a,i - 1/m_b,i| with
  m = sign(h) log10 |h|, the same invariants combined differently); not a metric, and not
  symmetric for I3.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from vservo.vision.errors import ShapeError
from vservo.vs.arrays import FloatArray, frozen

__all__ = ["HU_FLOOR", "hu_distance", "hu_features", "match_shapes_distance"]

HU_FLOOR = 1e-30
"""|h| below this counts as this (a symmetric shape's odd invariants are ~0: log10 -> -inf)."""


def _binary(mask: npt.ArrayLike) -> np.ndarray:
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ShapeError(f"a mask must be (H, W), got shape {m.shape}")
    b = (m != 0).astype(np.uint8)
    if not b.any():
        raise ShapeError("the mask is empty: no region to describe")
    return b


def hu_features(mask: npt.ArrayLike) -> FloatArray:
    """(7,) log-scaled Hu invariants of the non-zero pixels of ``mask`` (H, W)."""
    hu = cv2.HuMoments(cv2.moments(_binary(mask), binaryImage=True)).reshape(7)
    mag = np.maximum(np.abs(hu), HU_FLOOR)
    return frozen(-np.sign(hu) * np.log10(mag))


def hu_distance(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """Euclidean distance of two masks' :func:`hu_features`."""
    return float(np.linalg.norm(hu_features(a) - hu_features(b)))


def match_shapes_distance(
    a: npt.ArrayLike, b: npt.ArrayLike, method: int = cv2.CONTOURS_MATCH_I1
) -> float:
    """``cv2.matchShapes`` of two masks (H, W) (0: the same shape)."""
    return float(cv2.matchShapes(_binary(a), _binary(b), method, 0.0))
