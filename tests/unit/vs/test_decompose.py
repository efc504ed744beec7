"""K, R, C of a projection matrix."""

from __future__ import annotations

import numpy as np
import pytest

from tests.unit.vs.synthetic import CENTRE, camera, grid, intrinsics, look_at, paper_camera
from vservo.vs.decompose import decompose
from vservo.vs.dlt import estimate_projection
from vservo.vs.projection import project


def test_decompose_recovers_camera() -> None:
    C = CENTRE + np.array([1.3, 0.2, 0.15])
    K = intrinsics(skew=0.5)
    R = look_at(C, CENTRE, roll_deg=12.0)
    M = camera(K, R, C)
    for scale in (1.0, -2.5, 1e-3):
        cp = decompose(scale * M)
        np.testing.assert_allclose(cp.K, K, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(cp.R, R, atol=1e-12)
        np.testing.assert_allclose(cp.C, C, atol=1e-12)
        np.testing.assert_allclose(cp.t, -R @ C, atol=1e-12)
        assert cp.fx > 0 and cp.fy > 0
        assert np.isclose(np.linalg.det(cp.R), 1.0)
        assert (cp.fx, cp.fy, cp.cx, cp.cy, cp.skew) == pytest.approx(
            (K[0, 0], K[1, 1], K[0, 2], K[1, 2], 0.5)
        )


def test_decompose_of_estimated_matrix() -> None:
    M, K, R, C = paper_camera(roll_deg=-5.0)
    P = grid(3, 5, 3)
    cp = decompose(estimate_projection(P, project(M, P)).M)
    np.testing.assert_allclose(cp.K, K, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(cp.R, R, atol=1e-10)
    np.testing.assert_allclose(cp.C, C, atol=1e-9)
