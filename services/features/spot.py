"""Light-spot detector (Section 10's goal marker) (the brightest compact blob)."""

from __future__ import annotations

import cv2
import numpy as np

from services.features.types import PointResult


def detect_light_spot(
    img: np.ndarray, min_level: int = 235, max_area_px: int = 2000
) -> PointResult:
    """Sub-pixel centroid of the saturated blob, weighted by brightness above the level.

    ``img``: (H, W) uint8. Not found when there is no blob, or several of similar size
    (the spot is ambiguous then, and a wrong goal is worse than none).
    """
    mask = (img >= min_level).astype(np.uint8)
    n, _labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return PointResult(False, reason=f"no pixel brighter than {min_level}")
    areas = stats[1:, cv2.CC_STAT_AREA]
    order = np.argsort(areas)[::-1]
    best = int(order[0]) + 1
    if stats[best, cv2.CC_STAT_AREA] > max_area_px:
        return PointResult(False, reason="bright region too large for a light spot")
    if len(order) > 1 and areas[order[1]] > 0.5 * areas[order[0]]:
        return PointResult(False, reason="several bright blobs: light spot ambiguous")
    x, y, w, h = stats[best, :4]
    pad = 3
    x0, y0 = max(x - pad, 0), max(y - pad, 0)
    x1, y1 = min(x + w + pad, img.shape[1]), min(y + h + pad, img.shape[0])
    patch = img[y0:y1, x0:x1].astype(np.float64)
    wgt = np.clip(patch - (min_level - 40), 0, None)
    s = wgt.sum()
    if s <= 0:
        return PointResult(False, reason="empty light spot")
    ys, xs = np.mgrid[y0:y1, x0:x1]
    cx, cy = float((wgt * xs).sum() / s), float((wgt * ys).sum() / s)
    return PointResult(True, cx, cy, 1.0, f"blob of {int(stats[best, cv2.CC_STAT_AREA])} px")
