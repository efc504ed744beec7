"""The field of sharp view's maths on synthetic sharpness curves, without a cell.

Each curve is built with known near and far limits (where it crosses ``threshold`` x peak);
the limits found must be those, within the stated tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest

from vservo import calib
from vservo.cell import WorkingSpace
from vservo.errors import CalibrationError
from vservo.vs import project


def tent(t: np.ndarray, peak_m: float, near_m: float, far_m: float, thr: float) -> np.ndarray:
    """Piecewise linear, 1 at ``peak_m``, ``thr`` exactly at ``near_m`` and ``far_m``
    (different slopes each side), so linear interpolation between stops is exact."""
    left = 1.0 - (1.0 - thr) * (peak_m - t) / (peak_m - near_m)
    right = 1.0 - (1.0 - thr) * (t - peak_m) / (far_m - peak_m)
    return np.where(t <= peak_m, left, right)


def test_limits_of_a_piecewise_linear_curve_are_exact() -> None:
    thr = 0.95
    t = np.linspace(-0.16, 0.16, 17)  # the calibration's default scan: 20 mm steps
    peak, near, far = 0.0, -0.13, 0.125  # asymmetric: a swapped near/far would show
    lim = calib.sharp_limits(t, 0.4 * tent(t, peak, near, far, thr), thr)
    assert lim.near_bounded and lim.far_bounded
    assert lim.near_offset_m == pytest.approx(near, abs=1e-9)
    assert lim.far_offset_m == pytest.approx(far, abs=1e-9)
    assert lim.peak_offset_m == pytest.approx(0.0) and lim.peak_sharpness == pytest.approx(0.4)


def test_limits_of_a_smooth_curve_within_a_millimetre() -> None:
    # A Lorentzian-like blur curve s(t) = 1 / (1 + ((t - c) / w)^2) crosses thr x peak at
    # c +- w sqrt(1/thr - 1); off-centre peak, 61 stops over +-150 mm (5 mm apart).
    thr, c, w = 0.9, 0.012, 0.2
    t = np.linspace(-0.15, 0.15, 61)
    s = 1.0 / (1.0 + ((t - c) / w) ** 2)
    half = w * np.sqrt(1.0 / thr - 1.0)
    lim = calib.sharp_limits(t, s, thr)
    assert lim.near_offset_m == pytest.approx(c - half, abs=1e-3)
    assert lim.far_offset_m == pytest.approx(c + half, abs=1e-3)


def test_a_side_that_never_falls_is_unbounded_at_the_last_stop() -> None:
    thr = 0.95
    t = np.linspace(-0.1, 0.1, 11)
    s = tent(t, 0.08, -0.05, 0.2, thr)  # peak on a stop; far limit beyond the scan
    lim = calib.sharp_limits(t, s, thr)
    assert lim.near_bounded and lim.near_offset_m == pytest.approx(-0.05, abs=1e-9)
    assert not lim.far_bounded and lim.far_offset_m == pytest.approx(0.1)
    # Rising all along: peak 1.1 at the far end; 0.95 x 1.1 = 1.045 is crossed at t = 0.045.
    rising = calib.sharp_limits(t, t + 1.0, thr)
    assert not rising.far_bounded and rising.far_offset_m == pytest.approx(0.1)
    assert rising.near_bounded and rising.near_offset_m == pytest.approx(0.045, abs=1e-9)


def test_only_the_first_fall_from_the_peak_counts() -> None:
    # A second, lower bump beyond the far limit must not push the limit out.
    thr = 0.8
    t = np.linspace(0.0, 1.0, 11)
    s = np.array([0.1, 0.5, 1.0, 0.9, 0.7, 0.2, 0.85, 0.3, 0.1, 0.0, 0.0])
    lim = calib.sharp_limits(t, s, thr)
    assert lim.far_offset_m == pytest.approx(0.35, abs=1e-9)  # 0.9 -> 0.7 crosses 0.8 halfway
    assert lim.near_offset_m == pytest.approx(0.1 + 0.3 / 0.5 * 0.1, abs=1e-9)


@pytest.mark.parametrize(
    ("t", "s", "thr", "match"),
    [
        ([0.0, 0.1], [1.0], 0.9, "offsets for"),
        ([0.0, 0.0, 0.1], [1.0, 1.0, 1.0], 0.9, "strictly increasing"),
        ([0.0, 0.1, 0.2], [1.0, np.nan, 1.0], 0.9, "finite"),
        ([0.0, 0.1, 0.2], [1.0, 2.0, 1.0], 1.0, r"threshold must be in \(0, 1\)"),
    ],
)
def test_bad_profiles_are_refused(t: list, s: list, thr: float, match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        calib.sharp_limits(t, s, thr)


def test_scan_places_lie_on_the_axis_inside_the_box() -> None:
    box = WorkingSpace(centre_base_m=(0.0, 0.0, 0.0), size_m=(0.2, 0.2, 0.2))
    d = np.array([1.0, 0.0, 0.0])
    got = calib.scan_places([0.05, 0.0, 0.0], d, 0.2, 9, box)
    offs = [t for t, _ in got]
    # Offsets -0.2 .. 0.2 by 0.05; inside |0.05 + t| <= 0.1: t in [-0.15, 0.05].
    assert offs == pytest.approx([-0.15, -0.1, -0.05, 0.0, 0.05])
    for t, p in got:
        assert np.allclose(p, [0.05 + t, 0.0, 0.0])


def camera(f_px: float, size: tuple[int, int], centre: np.ndarray) -> np.ndarray:
    """(3, 4) a pinhole at ``centre`` looking along +X of the base frame (Z up)."""
    w, h = size
    K = np.array([[f_px, 0.0, (w - 1) / 2], [0.0, f_px, (h - 1) / 2], [0.0, 0.0, 1.0]])
    # Camera axes in the base frame: x_cam = -Y, y_cam = -Z, z_cam = +X.
    R = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    return K @ np.hstack([R, (-R @ centre)[:, None]])


def test_rectangles_are_the_image_corners_on_the_plane_normal_to_the_axis() -> None:
    size = (640, 480)
    c = np.array([-0.85, 0.02, 0.45])
    M = camera(1236.0, size, c)
    axis_pt, d = np.array([0.55, 0.02, 0.45]), np.array([1.0, 0.0, 0.0])
    for t in (-0.13, 0.0, 0.125):
        rect = calib.sharp_view_rectangle(M, axis_pt + t * d, d, size)
        assert rect.shape == (4, 3)
        # On the plane X = 0.55 + t, and projecting back to the corner pixels.
        assert np.allclose(rect[:, 0], 0.55 + t, atol=1e-9)
        assert np.allclose(project(M, rect), calib.image_corners_px(size), atol=1e-6)
        # Hand-computed half-width at depth 1.40 + t: (w - 1) / 2 / f x depth.
        depth = 1.40 + t
        assert np.ptp(rect[:, 1]) == pytest.approx(639.0 / 1236.0 * depth, rel=1e-9)
        assert np.ptp(rect[:, 2]) == pytest.approx(479.0 / 1236.0 * depth, rel=1e-9)


def test_field_of_sharp_view_assembles_limits_and_rectangles() -> None:
    size = (640, 480)
    M = camera(1236.0, size, np.array([-0.85, 0.0, 0.45]))
    p0, d = np.array([0.55, 0.0, 0.45]), np.array([1.0, 0.0, 0.0])
    t = np.linspace(-0.16, 0.16, 17)
    s = tent(t, 0.0, -0.13, 0.125, 0.95)
    sv = calib.field_of_sharp_view(M, p0, d, size, list(t), list(s), 0.95, camera=0)
    assert sv.near_offset_m == pytest.approx(-0.13) and sv.far_offset_m == pytest.approx(0.125)
    assert np.allclose(np.array(sv.near_corners_base_m)[:, 0], 0.55 - 0.13)
    assert np.allclose(np.array(sv.far_corners_base_m)[:, 0], 0.55 + 0.125)
    assert sv.profile_offset_m == pytest.approx(list(t)) and sv.sharpness_threshold == 0.95
    with pytest.raises(CalibrationError, match="camera 1: only 4 sharpness measurements"):
        calib.field_of_sharp_view(M, p0, d, size, list(t[:4]), list(s[:4]), 0.95, camera=1)
