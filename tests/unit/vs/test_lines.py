"""Triangulation (Section 10), optical axes, camera rays and line metrics (Section 5)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from tests.unit.vs.synthetic import CENTRE, EXTENT, HEIGHT, PROPS, WIDTH, paper_camera, unit_cube
from vservo.vs.exceptions import GeometryError
from vservo.vs.lines import (
    Line,
    back_project_ray,
    line_angle_deg,
    line_closest_distance,
    line_distance_at,
    optical_axis,
    principal_ray,
    triangulate,
)
from vservo.vs.projection import image_center, project


@PROPS
@given(u=unit_cube)
def test_triangulate_exact(u: np.ndarray) -> None:
    M1, *_ = paper_camera((1.4, -0.15, 0.05))
    M2, *_ = paper_camera((1.4, 0.15, 0.05))
    P = CENTRE + u * EXTENT
    ps = [project(M1, P), project(M2, P)]
    np.testing.assert_allclose(triangulate([M1, 7.0 * M2], ps), P, atol=1e-9)


def test_triangulate_errors() -> None:
    M1, *_ = paper_camera()
    with pytest.raises(GeometryError, match="at least 2"):
        triangulate([M1], [project(M1, CENTRE)])
    with pytest.raises(GeometryError, match="parallel"):
        triangulate([M1, M1], [project(M1, CENTRE)] * 2)


def test_principal_ray_is_the_optical_axis() -> None:
    M, K, R, C = paper_camera(roll_deg=4.0)
    for scale in (1.0, -3.0):
        ray = principal_ray(scale * M)
        np.testing.assert_allclose(ray.point, C, atol=1e-12)
        np.testing.assert_allclose(ray.direction, R[2], atol=1e-12)
        # Points ahead on the axis project to the principal point (cx, cy).
        for t in (0.5, 1.4, 3.0):
            np.testing.assert_allclose(project(M, ray.at(t)), K[:2, 2], atol=1e-9)


def test_optical_axis_from_two_points_on_the_principal_ray() -> None:
    M, *_ = paper_camera()
    ray = principal_ray(M)
    est = optical_axis(ray.at(1.5), ray.at(1.2))
    assert line_angle_deg(est, ray) < 1e-9
    assert line_distance_at(est, ray, CENTRE) < 1e-12
    assert line_closest_distance(est, ray) < 1e-12
    np.testing.assert_allclose(est.direction, -ray.direction, atol=1e-12)  # P1 -> P2
    with pytest.raises(GeometryError):
        optical_axis(CENTRE, CENTRE)


def test_image_centre_ray_differs_from_principal_ray_by_principal_point_offset() -> None:
    M, K, *_ = paper_camera()
    centre_ray = back_project_ray(M, image_center(WIDTH, HEIGHT))
    for t in (1.0, 2.0):
        np.testing.assert_allclose(
            project(M, centre_ray.at(t)), image_center(WIDTH, HEIGHT), atol=1e-9
        )
    offset_px = np.linalg.norm((image_center(WIDTH, HEIGHT) - K[:2, 2]) / np.diag(K)[:2])
    assert line_angle_deg(centre_ray, principal_ray(M)) == pytest.approx(
        np.degrees(np.arctan(offset_px)), rel=1e-3
    )


def test_line_metrics() -> None:
    a = Line(np.zeros(3), np.array([0.0, 0.0, 2.0]))
    assert np.isclose(np.linalg.norm(a.direction), 1.0)
    parallel = Line(np.array([0.003, 0.0, 5.0]), np.array([0.0, 0.0, -1.0]))
    assert line_angle_deg(a, parallel) == pytest.approx(0.0, abs=1e-12)
    assert line_distance_at(a, parallel, np.array([1.0, 1.0, 1.4])) == pytest.approx(0.003)
    assert line_closest_distance(a, parallel) == pytest.approx(0.003)
    # Crossing at the origin with 1 degree: closest approach 0, but 1.4 m out they differ.
    tilted = Line(np.zeros(3), np.array([np.sin(np.radians(1)), 0.0, np.cos(np.radians(1))]))
    assert line_angle_deg(a, tilted) == pytest.approx(1.0)
    assert line_closest_distance(a, tilted) == pytest.approx(0.0, abs=1e-15)
    assert line_distance_at(a, tilted, np.array([0.0, 0.0, 1.4])) == pytest.approx(
        1.4 * np.sin(np.radians(1))
    )
    skew = Line(np.array([0.0, 0.01, 0.0]), np.array([1.0, 0.0, 0.0]))
    assert line_angle_deg(a, skew) == pytest.approx(90.0)
    assert line_closest_distance(a, skew) == pytest.approx(0.01)
    with pytest.raises(GeometryError):
        Line(np.zeros(3), np.zeros(3))
