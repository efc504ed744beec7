"""The boundary points of the hand-tip detector on synthetic edges whose position is known
exactly (area-sampled, blurred): no pixel-phase ripple, no tilt towards the profiles'
Hough line (issue 10: the tip jumped by 0.1-0.2 px per 0.1 mm of hand motion)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from services.features.handtip import profiles
from services.features.handtip.profiles import crossings, fit_line


def _edge_image(x0: float, slope: float, sigma: float, h: int = 80, w: int = 80) -> np.ndarray:
    """Dark (20) left of x = x0 + slope (y - 40), bright (190) right: each pixel's exact
    bright share along x, averaged over 16 sub-rows, then a Gaussian blur of ``sigma`` px."""
    sub = (np.arange(16) + 0.5) / 16 - 0.5
    ys = np.arange(h)[:, None] + sub[None, :]  # (h, 16)
    edge = x0 + slope * (ys - 40.0)
    x = np.arange(w)[None, None, :]
    cover = np.clip(x + 0.5 - edge[:, :, None], 0.0, 1.0).mean(axis=1)  # (h, w)
    img = cover.astype(np.float32)
    if sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), sigma)
    return (20 + 170 * img).astype(np.float32)


def _crossing_at_40(img: np.ndarray, x_base: float) -> float:
    c = crossings(img, np.array([[x_base, 40.0]]), np.array([1.0, 0.0]), 6, 20.0)
    assert c.ok[0]
    return x_base + float(c.offset[0])


@pytest.mark.parametrize("sigma", [0.5, 0.8, 1.2])
def test_no_pixel_phase_ripple(sigma: float) -> None:
    errs = [_crossing_at_40(_edge_image(x0, 0.0, sigma), 40.3) - x0
            for x0 in np.linspace(40.0, 41.0, 11)]  # fmt: skip
    print(f"sigma {sigma}: range {np.ptp(errs):.4f} px, mean {np.mean(errs):+.4f} px")
    assert np.ptp(errs) <= 0.02
    assert abs(np.mean(errs)) <= 0.03


def test_the_50_percent_crossing_alone_ripples_more(monkeypatch: pytest.MonkeyPatch) -> None:
    """What the area refinement is for: without it the same edges ripple >= 5x as much."""
    def ripple() -> float:
        return float(np.ptp([_crossing_at_40(_edge_image(x0, 0.0, 0.5), 40.3) - x0
                             for x0 in np.linspace(40.0, 41.0, 11)]))  # fmt: skip

    with_area = ripple()
    monkeypatch.setattr(profiles, "AREA_REFINEMENT", False)
    assert ripple() >= 5.0 * with_area


@pytest.mark.parametrize("hough_off", [-0.02, -0.01, 0.0, 0.01, 0.02])
def test_side_line_does_not_follow_the_hough_line(hough_off: float) -> None:
    slope = 0.05
    img = _edge_image(40.0, slope, 0.8)
    s = np.arange(20.0, 60.0)
    base = np.column_stack([40.0 + (slope + hough_off) * (s - 40.0), s])
    a = math.atan(slope + hough_off)
    normal = np.array([math.cos(a), -math.sin(a)])
    c = crossings(img, base, normal, 6, 20.0)
    pts = base[c.ok] + c.offset[c.ok, None] * normal
    f = fit_line(pts[:, 1], pts[:, 0], len(s))
    assert f is not None
    print(f"Hough slope off by {hough_off:+.2f}: slope error {f.a - slope:+.5f}, "
          f"x error at y = 60: {f.at(60.0) - 41.0:+.4f} px")  # fmt: skip
    assert abs(f.a - slope) <= 0.0006
    assert abs(f.at(60.0) - 41.0) <= 0.012
