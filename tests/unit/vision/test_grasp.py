"""The grasp line of synthetic polygons and of synthetic overhead images (Section 6)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vservo.vision import (
    ShapeError,
    grasp_line,
    grasp_of_region,
    largest_contour,
    render_mask,
    segment_overhead,
    wrap_line_angle,
)


def rotated(points: np.ndarray, angle_rad: float, centre: np.ndarray) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return points @ np.array([[c, s], [-s, c]]) + centre


def line_angle_error(a: float, b: float) -> float:
    """Difference of two line directions, in [0, pi/2]."""
    return abs(math.remainder(a - b, math.pi))


def test_wrap_line_angle() -> None:
    assert wrap_line_angle(-math.pi / 2) == pytest.approx(math.pi / 2)
    assert wrap_line_angle(math.pi / 2) == pytest.approx(math.pi / 2)
    assert wrap_line_angle(math.pi) == pytest.approx(0.0)
    assert wrap_line_angle(3 * math.pi / 4) == pytest.approx(-math.pi / 4)
    assert wrap_line_angle(-3 * math.pi / 4) == pytest.approx(math.pi / 4)


@settings(max_examples=200, deadline=None)
@given(
    angle=st.floats(-math.pi, math.pi),
    cx=st.floats(50, 600),
    cy=st.floats(50, 400),
    aspect=st.floats(1.2, 4.0),
)
def test_rectangle_jaws_along_the_long_edge(angle: float, cx: float, cy: float,
                                            aspect: float) -> None:  # fmt: skip
    """Jaws parallel to the long edges, closing across the short side."""
    w, h = 30.0 * aspect, 30.0
    rect = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
    centre = np.array([cx, cy])
    g = grasp_line(rotated(rect, angle, centre), centre)
    assert -math.pi / 2 < g.angle_rad <= math.pi / 2
    assert line_angle_error(g.angle_rad, angle) < 1e-9
    assert line_angle_error(g.closing_angle_rad, angle + math.pi / 2) < 1e-9
    assert g.edge_length_px == pytest.approx(w)
    assert g.width_px == pytest.approx(h)
    assert g.runner_up_ratio == pytest.approx(1.0 / aspect)
    assert not g.round
    np.testing.assert_allclose(g.position_px, centre)


@pytest.mark.parametrize("seed", range(20))
def test_rotated_triangle_jaws_along_its_longest_side(seed: int) -> None:
    rng = np.random.default_rng(seed)
    # a scalene triangle: sides 70, ~55, ~40 px; its longest side runs along +x before rotation
    tri = np.array([[0.0, 0.0], [70.0, 0.0], [48.0, 38.0]])
    angle = float(rng.uniform(-math.pi, math.pi))
    centre = rng.uniform(100, 300, 2)
    poly = rotated(tri - tri.mean(axis=0), angle, centre)
    g = grasp_line(poly, poly.mean(axis=0))
    assert line_angle_error(g.angle_rad, angle) < 1e-9
    assert g.edge_length_px == pytest.approx(70.0)
    # across the side: the height of the opposite vertex above it
    assert g.width_px == pytest.approx(38.0)


def test_equilateral_triangle_is_ambiguous_not_round() -> None:
    poly = np.array([[math.cos(a), math.sin(a)] for a in (0.0, 2.094395, 4.18879)]) * 40 + 100
    g = grasp_line(poly, poly.mean(axis=0), contour_px=poly)
    assert g.runner_up_ratio == pytest.approx(1.0, abs=1e-6)
    assert not g.round


def synthetic_overhead(mask: np.ndarray, colour_rgb: tuple[int, int, int]) -> np.ndarray:
    """A grey table (a light gradient across it) with one coloured object on it."""
    h, w = 240, 320
    gx = np.linspace(150, 210, w, dtype=np.float32)
    img = np.repeat(np.repeat(gx[None, :, None], h, axis=0), 3, axis=2)
    y0, x0 = (h - mask.shape[0]) // 2, (w - mask.shape[1]) // 2
    roi = img[y0 : y0 + mask.shape[0], x0 : x0 + mask.shape[1]]
    roi[mask != 0] = colour_rgb
    return img.astype(np.uint8)


@pytest.mark.parametrize("seed", range(12))
def test_segmented_rectangle_grasp_follows_its_long_side(seed: int) -> None:
    """Mask -> colour image -> segmentation -> polygon -> grasp: the jaw direction is the
    rectangle's long side within 2 degrees at 60..140 px equivalent diameter."""
    rng = np.random.default_rng(100 + seed)
    angle = float(rng.uniform(-math.pi, math.pi))
    d = float(rng.uniform(60, 140))
    mask, _ = render_mask("rectangle_2to1", d, angle, tuple(rng.uniform(-0.5, 0.5, 2)))
    seg = segment_overhead(synthetic_overhead(mask, (200, 40, 30)))
    assert len(seg.regions) == 1
    g = grasp_of_region(seg.regions[0])
    # render_mask turns the outline by +angle in the y-down image
    assert math.degrees(line_angle_error(g.angle_rad, angle)) < 2.0, (angle, g.angle_rad)
    assert not g.round


def test_circle_is_round_any_orientation() -> None:
    for d in (30.0, 60.0, 120.0):
        seg = segment_overhead(synthetic_overhead(render_mask("circle", d, 0.3)[0], (30, 60, 220)))
        g = grasp_of_region(seg.regions[0])
        assert g.round, d
        assert g.angle_rad == 0.0
        assert g.closing_angle_rad == pytest.approx(math.pi / 2)
        assert g.width_px == pytest.approx(d, abs=2.5)


def test_hexagon_and_square_are_not_round() -> None:
    for name in ("hexagon", "square"):
        m = render_mask(name, 60.0, 0.2)[0]
        c = largest_contour(m)
        poly = cv2.approxPolyDP(c.astype(np.int32).reshape(-1, 1, 2), 3.0, True)[:, 0, :]
        assert not grasp_line(poly, c.mean(axis=0), contour_px=c).round, name


def test_degenerate_polygons_are_refused() -> None:
    with pytest.raises(ShapeError, match="K >= 3"):
        grasp_line(np.zeros((2, 2)), np.zeros(2))
    with pytest.raises(ShapeError, match="non-zero length"):
        grasp_line(np.ones((4, 2)), np.ones(2))


def test_a_cylinder_stretched_by_the_perspective_is_round() -> None:
    """A standing cylinder off the camera's foot images as a stadium (its top and side):
    round given the nadir, not round without; a square stretched the same way is not."""
    for stretch, direction in ((12.0, 0.3), (25.0, 2.0)):
        e = np.array([math.cos(direction), math.sin(direction)])
        t = np.linspace(0.0, 2.0 * math.pi, 400, endpoint=False)
        circle = 20.0 * np.column_stack([np.cos(t), np.sin(t)])
        outline = circle + np.where((circle @ e)[:, None] > 0, 0.5 * stretch, -0.5 * stretch) * e
        centre = np.array([300.0, 200.0])
        nadir = centre - 150.0 * e
        pts = outline + centre
        poly = cv2.approxPolyDP(pts.astype(np.float32).reshape(-1, 1, 2), 1.0, True)[:, 0, :]
        assert grasp_line(poly, centre, contour_px=pts, nadir_px=nadir).round, stretch
        assert not grasp_line(poly, centre, contour_px=pts).round, stretch
        sq = 20.0 * np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
        sq_pts = np.vstack([np.linspace(sq[k], sq[(k + 1) % 4], 100) for k in range(4)])
        sq_pts = sq_pts + np.where((sq_pts @ e)[:, None] > 0, 0.5 * stretch, -0.5 * stretch) * e
        sq_pts = sq_pts + centre
        assert not grasp_line(sq_pts[::100], centre, contour_px=sq_pts, nadir_px=nadir).round
