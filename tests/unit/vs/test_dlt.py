"""The robust DLT estimate of M (Section 4), on the paper's sample sets."""

from __future__ import annotations

import numpy as np
import pytest

from tests.unit.vs.synthetic import CENTRE, EXTENT, grid, paper_camera, unit_scale
from vservo.errors import (
    CalibrationError,
)
from vservo.vs.dlt import estimate_projection
from vservo.vs.exceptions import DegenerateSampleSetError
from vservo.vs.projection import normalize_projection, project


def test_dlt_exact_data_recovers_M() -> None:
    M, *_ = paper_camera(roll_deg=3.0)
    P = grid(3, 5, 3)  # the paper's 45 samples
    res = estimate_projection(P, project(M, P))
    np.testing.assert_allclose(unit_scale(res.M), unit_scale(M), atol=1e-10)
    np.testing.assert_allclose(res.M, normalize_projection(M), atol=1e-9)
    assert res.max_px < 1e-9 and res.rms_px < 1e-9
    assert res.n_used == 45 and res.inliers.all() and res.rejected == []
    assert res.residuals_px.shape == (45,)
    # Scaled so that xi is depth [m] and positive in front.
    assert np.isclose(np.linalg.norm(res.M[2, :3]), 1.0)
    xi = np.hstack([P, np.ones((45, 1))]) @ res.M[2]
    assert np.all(xi > 1.0) and np.all(xi < 2.0)
    assert np.isfinite(res.condition) and res.condition > 1.0


@pytest.mark.parametrize("shape", [(5, 9, 5), (3, 5, 3), (2, 2, 2)])
def test_dlt_noisy_paper_sets(shape: tuple[int, int, int]) -> None:
    """225, 45 and 8 (corner) samples as in Table 1, with 0.1 px detector noise."""
    rng = np.random.default_rng(sum(shape))
    M, *_ = paper_camera()
    P = grid(*shape)
    n = P.shape[0]
    p = project(M, P) + rng.normal(0.0, 0.1, (n, 2))
    res = estimate_projection(P, p)
    assert res.n_used == n and not res.rejected
    # Euclidean residual RMS of isotropic 0.1 px noise after fitting 11 parameters
    # is 0.1 * sqrt(2 (2n - 11) / (2n)), i.e. ~0.13 px for 45 samples, 0.08 for 8.
    expected = 0.1 * np.sqrt(2 * (2 * n - 11) / (2 * n))
    assert 0.5 * expected < res.rms_px < 1.6 * expected
    # The fitted M predicts fresh points in the working space to well under a pixel.
    test_pts = CENTRE + rng.uniform(-0.5, 0.5, (200, 3)) * EXTENT
    err = np.linalg.norm(project(res.M, test_pts) - project(M, test_pts), axis=1)
    assert err.max() < 0.5


def test_dlt_45_samples_rms_about_a_tenth_pixel() -> None:
    rng = np.random.default_rng(45)
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    res = estimate_projection(P, project(M, P) + rng.normal(0.0, 0.1, (45, 2)))
    assert 0.08 < res.rms_px < 0.2
    assert res.max_px < 0.5


def test_dlt_eight_corners_exact() -> None:
    M, *_ = paper_camera()
    P = grid(2, 2, 2)
    res = estimate_projection(P, project(M, P))
    assert res.max_px < 1e-9 and res.n_used == 8
    np.testing.assert_allclose(res.M, normalize_projection(M), atol=1e-9)


def test_dlt_rejects_outliers_with_reasons() -> None:
    rng = np.random.default_rng(7)
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    p = project(M, P) + rng.normal(0.0, 0.1, (45, 2))
    bad = [4, 17, 30]
    for i, k in enumerate(bad):
        ang = 2.0 * np.pi * i / 3
        p[k] += 20.0 * np.array([np.cos(ang), np.sin(ang)])
    res = estimate_projection(P, p)
    assert sorted(i for i, _ in res.rejected) == bad
    for _, reason in res.rejected:
        assert "residual" in reason and "threshold" in reason
    assert res.n_used == 42
    assert not res.inliers[bad].any() and res.inliers.sum() == 42
    assert all(res.residuals_px[bad] > 15.0)
    assert res.rms_px < 0.2
    test_pts = CENTRE + rng.uniform(-0.5, 0.5, (100, 3)) * EXTENT
    err = np.linalg.norm(project(res.M, test_pts) - project(M, test_pts), axis=1)
    assert err.max() < 0.3
    # Without rejection the same data give a visibly worse fit.
    raw = estimate_projection(P, p, outlier_px=None)
    assert raw.rejected == [] and raw.rms_px > 2.0


def test_dlt_too_many_outliers_raises() -> None:
    rng = np.random.default_rng(8)
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    p = project(M, P) + rng.normal(0.0, 0.1, (45, 2))
    bad = rng.choice(45, size=12, replace=False)  # 27 %: still a minority
    ang = rng.uniform(0, 2 * np.pi, 12)
    p[bad] += 20.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    res = estimate_projection(P, p)
    assert sorted(i for i, _ in res.rejected) == sorted(bad.tolist())
    with pytest.raises(CalibrationError, match="too many outliers"):
        estimate_projection(P, p, max_outlier_fraction=0.2)


def test_dlt_gross_contamination_caught_by_rms_limit() -> None:
    rng = np.random.default_rng(8)
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    p = project(M, P) + rng.uniform(-30.0, 30.0, (45, 2))
    with pytest.raises(CalibrationError, match=r"RMS .* > max_rms_px 1"):
        estimate_projection(P, p, max_rms_px=1.0)


def test_dlt_weights() -> None:
    rng = np.random.default_rng(9)
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    p = project(M, P) + rng.normal(0.0, 0.1, (45, 2))
    p[10] += 50.0
    w = np.ones(45)
    w[10] = 0.0
    res = estimate_projection(P, p, weights=w, outlier_px=None)
    assert res.rejected == [(10, "zero weight (confidence 0)")]
    assert res.n_used == 44 and not res.inliers[10]
    assert res.rms_px < 0.2
    with pytest.raises(CalibrationError, match="non-negative"):
        estimate_projection(P, p, weights=-w)


def test_dlt_too_few_samples() -> None:
    M, *_ = paper_camera()
    P = grid(2, 2, 2)[:5]
    with pytest.raises(CalibrationError, match=r"too few calibration samples: 5 given.*6"):
        estimate_projection(P, project(M, P))


def test_dlt_coplanar() -> None:
    M, *_ = paper_camera()
    P = grid(3, 5, 1)
    with pytest.raises(DegenerateSampleSetError, match="coplanar"):
        estimate_projection(P, project(M, P))
    assert issubclass(DegenerateSampleSetError, CalibrationError)


def test_dlt_collinear() -> None:
    M, *_ = paper_camera()
    P = CENTRE + np.linspace(-0.1, 0.1, 10)[:, None] * np.array([1.0, 2.0, 0.5])
    with pytest.raises(DegenerateSampleSetError, match="collinear"):
        estimate_projection(P, project(M, P))


def test_dlt_non_finite() -> None:
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    p = project(M, P)
    p[3, 1] = np.nan
    with pytest.raises(CalibrationError, match=r"non-finite .* index 3"):
        estimate_projection(P, p)
    P2 = P.copy()
    P2[0, 0] = np.inf
    with pytest.raises(CalibrationError, match="non-finite"):
        estimate_projection(P2, project(M, P))


def test_dlt_shape_mismatch() -> None:
    with pytest.raises(CalibrationError, match="mismatch"):
        estimate_projection(np.zeros((8, 3)), np.zeros((7, 2)))


def test_dlt_result_is_immutable() -> None:
    M, *_ = paper_camera()
    P = grid(2, 2, 2)
    res = estimate_projection(P, project(M, P))
    with pytest.raises(ValueError):
        res.M[0, 0] = 1.0
    with pytest.raises(AttributeError):
        res.rms_px = 0.0  # type: ignore[misc]
