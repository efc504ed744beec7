"""Lower half-ellipses by the Hough-type transform and their tangent points (Section 8):
synthetic images with exactly known ellipses, and the projective exactness of the
vanishing-point tangent against a 3-D circle seen by a random camera."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from vservo.vision.edges import edge_points
from vservo.vision.half_ellipse import (
    Ellipse,
    EllipseNotFoundError,
    EllipseSearch,
    find_lower_half_ellipse,
    tangent_point,
)
from vservo.vs import project

_SS = 16  # supersampling of the drawn images


def _draw(e: Ellipse, shape: tuple[int, int], seed: int, occlude_top: bool = True,
          line: bool = True) -> np.ndarray:  # fmt: skip
    """A dark ellipse on a light background, area-sampled, blurred and noisy; its upper
    half hidden by a mid-grey block (a peg above a hole) and a straight edge across."""
    h, w = shape
    big = np.full((h * _SS, w * _SS), 160, np.uint8)
    # pixel (i) of the small image covers big pixels [i S, (i + 1) S): its centre at i
    # is big coordinate i S + (S - 1) / 2
    c = (round((e.centre_px[0] + 0.5) * _SS * 16 - 8), round((e.centre_px[1] + 0.5) * _SS * 16 - 8))
    axes = (round(e.a_px * _SS * 16), round(e.b_px * _SS * 16))
    cv2.ellipse(big, c, axes, math.degrees(e.angle_rad), 0, 360, 30, -1, cv2.LINE_8, 4)
    if occlude_top:
        cx, cy = e.centre_px
        x0, x1 = int((cx - 0.8 * e.a_px) * _SS), int((cx + 0.8 * e.a_px) * _SS)
        cv2.rectangle(big, (x0, 0), (x1, int((cy - 0.5 * e.b_px) * _SS)), 90, -1)
    if line:
        y = int((e.centre_px[1] + e.b_px + 6) * _SS)
        cv2.line(big, (0, y), (w * _SS, y + 3 * _SS), 110, 2 * _SS)
    img = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32)
    rng = np.random.default_rng(seed)
    return np.clip(cv2.GaussianBlur(img, (0, 0), 0.7) + rng.normal(0, 0.5, img.shape), 0, 255)


def _random_ellipse(rng: np.random.Generator) -> Ellipse:
    """As the cell's holes and pegs image at the assembly view: a 22-34 px, b/a 0.33-0.45
    (flatter ones put the tangent point's x at the mercy of the angle: dx ~ a^2/b dtheta)."""
    a = rng.uniform(22, 34)
    return Ellipse((100 + rng.uniform(-5, 5), 80 + rng.uniform(-5, 5)), a,
                   a * rng.uniform(0.33, 0.45), rng.uniform(-0.08, 0.08))  # fmt: skip


@pytest.mark.parametrize("seed", range(8))
def test_the_transform_finds_the_lower_half_under_an_occluder_and_beside_a_line(seed: int) -> None:
    rng = np.random.default_rng(seed)
    true = _random_ellipse(rng)
    img = _draw(true, (170, 200), seed)
    half = find_lower_half_ellipse(edge_points(img, (40, 30, 160, 130)), EllipseSearch((15, 45)))
    e = half.ellipse
    assert np.hypot(*(np.subtract(e.centre_px, true.centre_px))) < 0.4
    assert abs(e.a_px - true.a_px) < 0.6 and abs(e.b_px - true.b_px) < 0.5
    v = (1.0, 0.04, 0.0)
    dx, dy = np.abs(tangent_point(e, v) - tangent_point(true, v))
    # x along the flat bottom is the weak coordinate: dx ~ a^2/b times the angle's error
    assert dx < 0.6 and dy < 0.3
    # every inlier is on the lower half (the block's edge does not count)
    below = (half.inliers_px - np.asarray(true.centre_px)) @ np.array(
        [-math.sin(true.angle_rad), math.cos(true.angle_rad)])
    assert np.all(below > -1.0)
    assert half.coverage > 0.8


def test_no_ellipse_of_the_size_sought_is_refused() -> None:
    true = Ellipse((100.0, 80.0), 30.0, 11.0, 0.0)
    img = _draw(true, (170, 200), 0)
    with pytest.raises(EllipseNotFoundError, match="semi-major axis|size sought|seen along"):
        find_lower_half_ellipse(edge_points(img, (40, 30, 160, 130)), EllipseSearch((45, 60)))
    blank = np.full((120, 160), 120.0) + np.random.default_rng(0).normal(0, 0.5, (120, 160))
    with pytest.raises(EllipseNotFoundError):
        find_lower_half_ellipse(edge_points(blank), EllipseSearch((15, 45)))


def test_conic_round_trip() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        e = _random_ellipse(rng)
        f = Ellipse.from_conic(7.3 * e.conic())
        np.testing.assert_allclose([*f.centre_px, f.a_px, f.b_px], [*e.centre_px, e.a_px, e.b_px],
                                   atol=1e-9)  # fmt: skip
        assert abs(math.remainder(f.angle_rad - e.angle_rad, math.pi)) < 1e-9
        pts = e.points(rng.uniform(0, 2 * math.pi, 10))
        assert np.all(e.distance_px(pts) < 1e-9)


@pytest.mark.parametrize("seed", range(10))
def test_vanishing_point_tangents_are_the_projected_3d_tangent_points(seed: int) -> None:
    """A horizontal circle and a direction in its plane, seen by a random camera from
    above: the tangent point through the direction's vanishing point is the image of the
    3-D point whose tangent is parallel to the direction -- in any camera (Fig. 10(b))."""
    rng = np.random.default_rng(seed)
    centre = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0])
    r = rng.uniform(0.01, 0.03)
    yaw = rng.uniform(-0.6, 0.6)
    a = np.array([math.cos(yaw), math.sin(yaw), 0.0])  # the board's long edges
    n = np.array([a[1], -a[0], 0.0])  # in the plane, normal to them
    # camera ~1.4 m away, 15-35 deg above the plane, looking at the circle
    elev, az = math.radians(rng.uniform(15, 35)), rng.uniform(-0.3, 0.3)
    C = 1.4 * np.array([math.cos(elev) * math.cos(az), math.cos(elev) * math.sin(az),
                        math.sin(elev)])  # fmt: skip
    fwd = (centre - C) / np.linalg.norm(centre - C)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    R = np.vstack([right, down, fwd])
    K = np.array([[1800.0, 0, 320], [0, 1800.0, 240], [0, 0, 1]])
    P = K @ np.column_stack([R, -R @ C])
    if n @ (C - centre) < 0:
        n = -n  # the near side
    H = P[:, [0, 1, 3]]  # plane z = 0 -> image
    Cp = np.diag([1.0, 1.0, -r * r])
    Cp[:2, 2] = Cp[2, :2] = -centre[:2]
    Cp[2, 2] = centre[:2] @ centre[:2] - r * r
    Hi = np.linalg.inv(H)
    e = Ellipse.from_conic(Hi.T @ Cp @ Hi)
    v = P @ np.array([*a, 0.0])
    want = project(P, centre + r * n)
    np.testing.assert_allclose(tangent_point(e, v), want, atol=1e-6)
    # the paper's rule (the direction of a line through elsewhere on the plane) is not exact
    far = centre - 0.09 * n
    d = project(P, far + 0.1 * a) - project(P, far - 0.1 * a)
    err = float(np.hypot(*(tangent_point(e, (*d, 0.0)) - want)))
    assert err < 3.0
