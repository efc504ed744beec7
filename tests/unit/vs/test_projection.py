"""Projection (eqs. 6-8), its Jacobian (9), the stacked Jacobian (11), the image centre."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from tests.unit.vs.synthetic import (
    CENTRE,
    EXTENT,
    PROPS,
    camera_params,
    grid,
    paper_camera,
    random_camera,
    unit_cube,
)
from vservo.errors import (
    VservoError,
)
from vservo.vs.exceptions import GeometryError, PrincipalPlaneError
from vservo.vs.projection import image_center, jacobian, project, stacked_jacobian


def test_project_single_and_batch_agree_and_match_pinhole() -> None:
    M, K, R, C = paper_camera()
    P = grid(3, 3, 3)
    batch = project(M, P)
    assert batch.shape == (27, 2)
    for i, Pi in enumerate(P):
        single = project(M, Pi)
        assert single.shape == (2,)
        np.testing.assert_allclose(single, batch[i], rtol=0, atol=1e-12)
        cam = R @ (Pi - C)
        np.testing.assert_allclose(single, (K @ cam)[:2] / cam[2], atol=1e-9)
    # The centre of the working space is where the camera looks: its principal point.
    np.testing.assert_allclose(project(M, CENTRE), K[:2, 2], atol=1e-9)


def test_project_is_scale_invariant() -> None:
    M, *_ = paper_camera()
    P = grid(2, 2, 2)
    np.testing.assert_allclose(project(-3.7 * M, P), project(M, P), atol=1e-9)


def test_project_raises_on_principal_plane() -> None:
    M, _, R, C = paper_camera()
    on_plane = C + 0.5 * R[0]  # sideways from the centre: xi = 0
    with pytest.raises(PrincipalPlaneError, match="principal plane"):
        project(M, on_plane)
    with pytest.raises(PrincipalPlaneError, match="index 1"):
        project(M, np.vstack([CENTRE, on_plane]))
    with pytest.raises(PrincipalPlaneError):
        jacobian(M, on_plane)
    assert issubclass(PrincipalPlaneError, VservoError)


def test_project_rejects_bad_input() -> None:
    M, *_ = paper_camera()
    with pytest.raises(GeometryError):
        project(M, np.array([1.0, np.nan, 0.0]))
    with pytest.raises(GeometryError):
        project(M[:2], CENTRE)
    with pytest.raises(GeometryError):
        project(M, np.zeros((4, 2)))


def fd_jacobian(M: np.ndarray, P: np.ndarray, h: float = 1e-5) -> np.ndarray:
    J = np.zeros((2, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = h
        J[:, j] = (project(M, P + d) - project(M, P - d)) / (2 * h)
    return J


@PROPS
@given(params=camera_params, u=unit_cube)
def test_jacobian_matches_central_differences(params: dict, u: np.ndarray) -> None:
    M = random_camera(params)
    P = CENTRE + u * EXTENT
    J = jacobian(M, P)
    assert J.shape == (2, 3)
    J_fd = fd_jacobian(M, P)
    assert np.linalg.norm(J - J_fd) / np.linalg.norm(J) < 1e-6


def test_jacobian_is_eq9_elementwise_and_scale_invariant() -> None:
    M, *_ = paper_camera(roll_deg=7.0)
    P = CENTRE + np.array([0.05, -0.1, 0.02])
    Ph = np.append(P, 1.0)
    xi = M[2] @ Ph
    expected = np.array(
        [[(M[i, j] * xi - M[2, j] * (M[i] @ Ph)) / xi**2 for j in range(3)] for i in range(2)]
    )
    np.testing.assert_allclose(jacobian(M, P), expected, rtol=1e-14)
    np.testing.assert_allclose(jacobian(0.01 * M, P), expected, rtol=1e-12)


def test_stacked_jacobian_is_eq11() -> None:
    M1, *_ = paper_camera((1.4, -0.15, 0.05))
    M2, *_ = paper_camera((1.4, 0.15, 0.05))
    P = CENTRE + np.array([0.02, 0.1, -0.05])
    J = stacked_jacobian([M1, M2], P)
    assert J.shape == (4, 3)
    np.testing.assert_array_equal(J[:2], jacobian(M1, P))
    np.testing.assert_array_equal(J[2:], jacobian(M2, P))
    with pytest.raises(GeometryError):
        stacked_jacobian([], P)


def test_image_center() -> None:
    np.testing.assert_array_equal(image_center(640, 480), [319.5, 239.5])
