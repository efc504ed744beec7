"""Tests of vservo.vs against synthetic pinhole cameras K [R | t].

The scene follows the paper's Section 10: a 0.2 x 0.4 x 0.2 m working space whose centre is
1.4 m from the camera, f = 1236 px, 640 x 480 images.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vservo.errors import CalibrationError, SingularJacobianError, VservoError
from vservo.vs import geometry as g

F_PX = 1236.0
WIDTH, HEIGHT = 640, 480
CENTRE = np.array([0.6, 0.0, 0.3])
EXTENT = np.array([0.2, 0.4, 0.2])

# Repeatable in CI: no example database, derandomised search.
PROPS = settings(derandomize=True, database=None, deadline=None, max_examples=40)


def rot_axis(axis: Sequence[float] | np.ndarray, deg: float) -> np.ndarray:
    a = np.radians(deg)
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * Kx + (1 - np.cos(a)) * Kx @ Kx


def look_at(C: np.ndarray, target: np.ndarray, roll_deg: float = 0.0) -> np.ndarray:
    """Rotation base -> camera with camera z towards ``target``, image y down."""
    z = target - C
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.vstack([x, y, z])
    return rot_axis([0, 0, 1], roll_deg) @ R


def intrinsics(f: float = F_PX, cx: float = 325.0, cy: float = 236.0, skew: float = 0.0):
    return np.array([[f, skew, cx], [0.0, f * 1.01, cy], [0.0, 0.0, 1.0]])


def camera(K: np.ndarray, R: np.ndarray, C: np.ndarray) -> np.ndarray:
    return K @ np.hstack([R, (-R @ C)[:, None]])


def paper_camera(offset=(1.4, -0.15, 0.05), roll_deg: float = 0.0):
    C = CENTRE + np.asarray(offset, float)
    K = intrinsics()
    R = look_at(C, CENTRE, roll_deg)
    return camera(K, R, C), K, R, C


def grid(nx: int, ny: int, nz: int) -> np.ndarray:
    axes = [np.linspace(-0.5, 0.5, n) if n > 1 else np.zeros(1) for n in (nx, ny, nz)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return CENTRE + pts * EXTENT


def unit_scale(M: np.ndarray) -> np.ndarray:
    M = M / np.linalg.norm(M)
    return M if M[2, 2] >= 0 else -M


camera_params = st.fixed_dictionaries(
    {
        "f": st.floats(400.0, 3000.0),
        "cx": st.floats(250.0, 390.0),
        "cy": st.floats(190.0, 290.0),
        "dist": st.floats(0.8, 2.5),
        "az": st.floats(-60.0, 60.0),
        "el": st.floats(-30.0, 30.0),
        "roll": st.floats(-30.0, 30.0),
    }
)
unit_cube = hnp.arrays(np.float64, 3, elements=st.floats(-0.5, 0.5))


def random_camera(p: dict) -> np.ndarray:
    az, el = np.radians(p["az"]), np.radians(p["el"])
    direction = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    C = CENTRE + p["dist"] * direction
    return camera(intrinsics(p["f"], p["cx"], p["cy"]), look_at(C, CENTRE, p["roll"]), C)


# ----------------------------------------------------------------- projection, eq. (6)-(8)


def test_project_single_and_batch_agree_and_match_pinhole() -> None:
    M, K, R, C = paper_camera()
    P = grid(3, 3, 3)
    batch = g.project(M, P)
    assert batch.shape == (27, 2)
    for i, Pi in enumerate(P):
        single = g.project(M, Pi)
        assert single.shape == (2,)
        np.testing.assert_allclose(single, batch[i], rtol=0, atol=1e-12)
        cam = R @ (Pi - C)
        np.testing.assert_allclose(single, (K @ cam)[:2] / cam[2], atol=1e-9)
    # The centre of the working space is where the camera looks: its principal point.
    np.testing.assert_allclose(g.project(M, CENTRE), K[:2, 2], atol=1e-9)


def test_project_is_scale_invariant() -> None:
    M, *_ = paper_camera()
    P = grid(2, 2, 2)
    np.testing.assert_allclose(g.project(-3.7 * M, P), g.project(M, P), atol=1e-9)


def test_project_raises_on_principal_plane() -> None:
    M, _, R, C = paper_camera()
    on_plane = C + 0.5 * R[0]  # sideways from the centre: xi = 0
    with pytest.raises(g.PrincipalPlaneError, match="principal plane"):
        g.project(M, on_plane)
    with pytest.raises(g.PrincipalPlaneError, match="index 1"):
        g.project(M, np.vstack([CENTRE, on_plane]))
    with pytest.raises(g.PrincipalPlaneError):
        g.jacobian(M, on_plane)
    assert issubclass(g.PrincipalPlaneError, VservoError)


def test_project_rejects_bad_input() -> None:
    M, *_ = paper_camera()
    with pytest.raises(g.GeometryError):
        g.project(M, np.array([1.0, np.nan, 0.0]))
    with pytest.raises(g.GeometryError):
        g.project(M[:2], CENTRE)
    with pytest.raises(g.GeometryError):
        g.project(M, np.zeros((4, 2)))


# ----------------------------------------------------------------- Jacobian, eq. (9), (11)


def fd_jacobian(M: np.ndarray, P: np.ndarray, h: float = 1e-5) -> np.ndarray:
    J = np.zeros((2, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = h
        J[:, j] = (g.project(M, P + d) - g.project(M, P - d)) / (2 * h)
    return J


@PROPS
@given(params=camera_params, u=unit_cube)
def test_jacobian_matches_central_differences(params: dict, u: np.ndarray) -> None:
    M = random_camera(params)
    P = CENTRE + u * EXTENT
    J = g.jacobian(M, P)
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
    np.testing.assert_allclose(g.jacobian(M, P), expected, rtol=1e-14)
    np.testing.assert_allclose(g.jacobian(0.01 * M, P), expected, rtol=1e-12)


def test_stacked_jacobian_is_eq11() -> None:
    M1, *_ = paper_camera((1.4, -0.15, 0.05))
    M2, *_ = paper_camera((1.4, 0.15, 0.05))
    P = CENTRE + np.array([0.02, 0.1, -0.05])
    J = g.stacked_jacobian([M1, M2], P)
    assert J.shape == (4, 3)
    np.testing.assert_array_equal(J[:2], g.jacobian(M1, P))
    np.testing.assert_array_equal(J[2:], g.jacobian(M2, P))
    with pytest.raises(g.GeometryError):
        g.stacked_jacobian([], P)


# ----------------------------------------------------------------- pinv, eq. (12)


# Rounded to 1e-3 so entries are 0 or >= 1e-3 in size: subnormal products would make
# J^T J underflow to singular although J itself is fine.
well_conditioned = hnp.arrays(
    np.float64,
    st.sampled_from([(4, 3), (6, 4), (3, 3), (2, 2)]),
    elements=st.floats(-1e3, 1e3).map(lambda v: round(v, 3)),
)


@PROPS
@given(J=well_conditioned)
def test_pinv_matches_numpy(J: np.ndarray) -> None:
    if g.condition_number(J) > 1e6:
        with pytest.raises(SingularJacobianError):
            g.pinv(J, max_condition=1e6)
        return
    Jp = g.pinv(J, max_condition=1e6)
    assert Jp.shape == (J.shape[1], J.shape[0])
    ref = np.linalg.pinv(J)
    np.testing.assert_allclose(Jp, ref, atol=1e-9 * np.abs(ref).max())
    if g.condition_number(J) < 1e4:  # eq. (12) literally squares the condition number
        literal = np.linalg.inv(J.T @ J) @ J.T
        np.testing.assert_allclose(Jp, literal, atol=1e-6 * np.abs(ref).max())


def test_pinv_of_square_is_inverse() -> None:
    M, *_ = paper_camera()
    J2 = g.restrict_columns(g.jacobian(M, CENTRE + 0.01), (1, 2))
    assert J2.shape == (2, 2)
    np.testing.assert_allclose(g.pinv(J2), np.linalg.inv(J2), rtol=1e-12)
    np.testing.assert_allclose(g.pinv(J2) @ J2, np.eye(2), atol=1e-12)


def test_pinv_stereo_is_left_inverse() -> None:
    M1, *_ = paper_camera((1.4, -0.15, 0.05))
    M2, *_ = paper_camera((1.4, 0.15, 0.05))
    J = g.stacked_jacobian([M1, M2], CENTRE)
    np.testing.assert_allclose(g.pinv(J) @ J, np.eye(3), atol=1e-12)


def test_pinv_guards_condition_number() -> None:
    J = np.array([[1.0, 0.0], [0.0, 1e-10], [0.0, 0.0]])
    with pytest.raises(SingularJacobianError, match=r"condition number 1e\+10"):
        g.pinv(J)
    with pytest.raises(SingularJacobianError, match="condition number inf"):
        g.pinv(np.array([[1.0, 2.0], [2.0, 4.0]]))
    with pytest.raises(SingularJacobianError, match="fewer measurement rows"):
        g.pinv(np.ones((2, 3)))
    with pytest.raises(SingularJacobianError, match="non-finite"):
        g.pinv(np.array([[np.nan, 0.0], [0.0, 1.0]]))
    # The limit is a parameter.
    g.pinv(J, max_condition=1e11)


def test_restrict_columns() -> None:
    J = np.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(g.restrict_columns(J, (1, 2)), [[1, 2], [4, 5]])
    with pytest.raises(g.GeometryError):
        g.restrict_columns(J, (3,))
    with pytest.raises(g.GeometryError):
        g.restrict_columns(J, (1, 1))


def test_image_center() -> None:
    np.testing.assert_array_equal(g.image_center(640, 480), [319.5, 239.5])


# ----------------------------------------------------------------- DLT, Section 4


def test_dlt_exact_data_recovers_M() -> None:
    M, *_ = paper_camera(roll_deg=3.0)
    P = grid(3, 5, 3)  # the paper's 45 samples
    res = g.estimate_projection(P, g.project(M, P))
    np.testing.assert_allclose(unit_scale(res.M), unit_scale(M), atol=1e-10)
    np.testing.assert_allclose(res.M, g.normalize_projection(M), atol=1e-9)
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
    p = g.project(M, P) + rng.normal(0.0, 0.1, (n, 2))
    res = g.estimate_projection(P, p)
    assert res.n_used == n and not res.rejected
    # Euclidean residual RMS of isotropic 0.1 px noise after fitting 11 parameters
    # is 0.1 * sqrt(2 (2n - 11) / (2n)), i.e. ~0.13 px for 45 samples, 0.08 for 8.
    expected = 0.1 * np.sqrt(2 * (2 * n - 11) / (2 * n))
    assert 0.5 * expected < res.rms_px < 1.6 * expected
    # The fitted M predicts fresh points in the working space to well under a pixel.
    test_pts = CENTRE + rng.uniform(-0.5, 0.5, (200, 3)) * EXTENT
    err = np.linalg.norm(g.project(res.M, test_pts) - g.project(M, test_pts), axis=1)
    assert err.max() < 0.5


def test_dlt_45_samples_rms_about_a_tenth_pixel() -> None:
    rng = np.random.default_rng(45)
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    res = g.estimate_projection(P, g.project(M, P) + rng.normal(0.0, 0.1, (45, 2)))
    assert 0.08 < res.rms_px < 0.2
    assert res.max_px < 0.5


def test_dlt_eight_corners_exact() -> None:
    M, *_ = paper_camera()
    P = grid(2, 2, 2)
    res = g.estimate_projection(P, g.project(M, P))
    assert res.max_px < 1e-9 and res.n_used == 8
    np.testing.assert_allclose(res.M, g.normalize_projection(M), atol=1e-9)


def test_dlt_rejects_outliers_with_reasons() -> None:
    rng = np.random.default_rng(7)
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    p = g.project(M, P) + rng.normal(0.0, 0.1, (45, 2))
    bad = [4, 17, 30]
    for i, k in enumerate(bad):
        ang = 2.0 * np.pi * i / 3
        p[k] += 20.0 * np.array([np.cos(ang), np.sin(ang)])
    res = g.estimate_projection(P, p)
    assert sorted(i for i, _ in res.rejected) == bad
    for _, reason in res.rejected:
        assert "residual" in reason and "threshold" in reason
    assert res.n_used == 42
    assert not res.inliers[bad].any() and res.inliers.sum() == 42
    assert all(res.residuals_px[bad] > 15.0)
    assert res.rms_px < 0.2
    test_pts = CENTRE + rng.uniform(-0.5, 0.5, (100, 3)) * EXTENT
    err = np.linalg.norm(g.project(res.M, test_pts) - g.project(M, test_pts), axis=1)
    assert err.max() < 0.3
    # Without rejection the same data give a visibly worse fit.
    raw = g.estimate_projection(P, p, outlier_px=None)
    assert raw.rejected == [] and raw.rms_px > 2.0


def test_dlt_too_many_outliers_raises() -> None:
    rng = np.random.default_rng(8)
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    p = g.project(M, P) + rng.normal(0.0, 0.1, (45, 2))
    bad = rng.choice(45, size=12, replace=False)  # 27 %: still a minority
    ang = rng.uniform(0, 2 * np.pi, 12)
    p[bad] += 20.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    res = g.estimate_projection(P, p)
    assert sorted(i for i, _ in res.rejected) == sorted(bad.tolist())
    with pytest.raises(CalibrationError, match="too many outliers"):
        g.estimate_projection(P, p, max_outlier_fraction=0.2)


def test_dlt_gross_contamination_caught_by_rms_limit() -> None:
    rng = np.random.default_rng(8)
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    p = g.project(M, P) + rng.uniform(-30.0, 30.0, (45, 2))
    with pytest.raises(CalibrationError, match=r"RMS .* > max_rms_px 1"):
        g.estimate_projection(P, p, max_rms_px=1.0)


def test_dlt_weights() -> None:
    rng = np.random.default_rng(9)
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    p = g.project(M, P) + rng.normal(0.0, 0.1, (45, 2))
    p[10] += 50.0
    w = np.ones(45)
    w[10] = 0.0
    res = g.estimate_projection(P, p, weights=w, outlier_px=None)
    assert res.rejected == [(10, "zero weight (confidence 0)")]
    assert res.n_used == 44 and not res.inliers[10]
    assert res.rms_px < 0.2
    with pytest.raises(CalibrationError, match="non-negative"):
        g.estimate_projection(P, p, weights=-w)


def test_dlt_too_few_samples() -> None:
    M, *_ = paper_camera()
    P = grid(2, 2, 2)[:5]
    with pytest.raises(CalibrationError, match=r"too few calibration samples: 5 given.*6"):
        g.estimate_projection(P, g.project(M, P))


def test_dlt_coplanar() -> None:
    M, *_ = paper_camera()
    P = grid(3, 5, 1)
    with pytest.raises(g.DegenerateSampleSetError, match="coplanar"):
        g.estimate_projection(P, g.project(M, P))
    assert issubclass(g.DegenerateSampleSetError, CalibrationError)


def test_dlt_collinear() -> None:
    M, *_ = paper_camera()
    P = CENTRE + np.linspace(-0.1, 0.1, 10)[:, None] * np.array([1.0, 2.0, 0.5])
    with pytest.raises(g.DegenerateSampleSetError, match="collinear"):
        g.estimate_projection(P, g.project(M, P))


def test_dlt_non_finite() -> None:
    M, *_ = paper_camera()
    P = grid(3, 5, 3)
    p = g.project(M, P)
    p[3, 1] = np.nan
    with pytest.raises(CalibrationError, match=r"non-finite .* index 3"):
        g.estimate_projection(P, p)
    P2 = P.copy()
    P2[0, 0] = np.inf
    with pytest.raises(CalibrationError, match="non-finite"):
        g.estimate_projection(P2, g.project(M, P))


def test_dlt_shape_mismatch() -> None:
    with pytest.raises(CalibrationError, match="mismatch"):
        g.estimate_projection(np.zeros((8, 3)), np.zeros((7, 2)))


def test_dlt_result_is_immutable() -> None:
    M, *_ = paper_camera()
    P = grid(2, 2, 2)
    res = g.estimate_projection(P, g.project(M, P))
    with pytest.raises(ValueError):
        res.M[0, 0] = 1.0
    with pytest.raises(AttributeError):
        res.rms_px = 0.0  # type: ignore[misc]


# ----------------------------------------------------------------- decomposition


def test_decompose_recovers_camera() -> None:
    C = CENTRE + np.array([1.3, 0.2, 0.15])
    K = intrinsics(skew=0.5)
    R = look_at(C, CENTRE, roll_deg=12.0)
    M = camera(K, R, C)
    for scale in (1.0, -2.5, 1e-3):
        cp = g.decompose(scale * M)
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
    cp = g.decompose(g.estimate_projection(P, g.project(M, P)).M)
    np.testing.assert_allclose(cp.K, K, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(cp.R, R, atol=1e-10)
    np.testing.assert_allclose(cp.C, C, atol=1e-9)


# ----------------------------------------------------------------- triangulation


@PROPS
@given(u=unit_cube)
def test_triangulate_exact(u: np.ndarray) -> None:
    M1, *_ = paper_camera((1.4, -0.15, 0.05))
    M2, *_ = paper_camera((1.4, 0.15, 0.05))
    P = CENTRE + u * EXTENT
    ps = [g.project(M1, P), g.project(M2, P)]
    np.testing.assert_allclose(g.triangulate([M1, 7.0 * M2], ps), P, atol=1e-9)


def test_triangulate_errors() -> None:
    M1, *_ = paper_camera()
    with pytest.raises(g.GeometryError, match="at least 2"):
        g.triangulate([M1], [g.project(M1, CENTRE)])
    with pytest.raises(g.GeometryError, match="parallel"):
        g.triangulate([M1, M1], [g.project(M1, CENTRE)] * 2)


# ----------------------------------------------------------------- lines, Section 5


def test_principal_ray_is_the_optical_axis() -> None:
    M, K, R, C = paper_camera(roll_deg=4.0)
    for scale in (1.0, -3.0):
        ray = g.principal_ray(scale * M)
        np.testing.assert_allclose(ray.point, C, atol=1e-12)
        np.testing.assert_allclose(ray.direction, R[2], atol=1e-12)
        # Points ahead on the axis project to the principal point (cx, cy).
        for t in (0.5, 1.4, 3.0):
            np.testing.assert_allclose(g.project(M, ray.at(t)), K[:2, 2], atol=1e-9)


def test_optical_axis_from_two_points_on_the_principal_ray() -> None:
    M, *_ = paper_camera()
    ray = g.principal_ray(M)
    est = g.optical_axis(ray.at(1.5), ray.at(1.2))
    assert g.line_angle_deg(est, ray) < 1e-9
    assert g.line_distance_at(est, ray, CENTRE) < 1e-12
    assert g.line_closest_distance(est, ray) < 1e-12
    np.testing.assert_allclose(est.direction, -ray.direction, atol=1e-12)  # P1 -> P2
    with pytest.raises(g.GeometryError):
        g.optical_axis(CENTRE, CENTRE)


def test_image_centre_ray_differs_from_principal_ray_by_principal_point_offset() -> None:
    M, K, *_ = paper_camera()
    centre_ray = g.back_project_ray(M, g.image_center(WIDTH, HEIGHT))
    for t in (1.0, 2.0):
        np.testing.assert_allclose(
            g.project(M, centre_ray.at(t)), g.image_center(WIDTH, HEIGHT), atol=1e-9
        )
    offset_px = np.linalg.norm((g.image_center(WIDTH, HEIGHT) - K[:2, 2]) / np.diag(K)[:2])
    assert g.line_angle_deg(centre_ray, g.principal_ray(M)) == pytest.approx(
        np.degrees(np.arctan(offset_px)), rel=1e-3
    )


def test_line_metrics() -> None:
    a = g.Line(np.zeros(3), np.array([0.0, 0.0, 2.0]))
    assert np.isclose(np.linalg.norm(a.direction), 1.0)
    parallel = g.Line(np.array([0.003, 0.0, 5.0]), np.array([0.0, 0.0, -1.0]))
    assert g.line_angle_deg(a, parallel) == pytest.approx(0.0, abs=1e-12)
    assert g.line_distance_at(a, parallel, np.array([1.0, 1.0, 1.4])) == pytest.approx(0.003)
    assert g.line_closest_distance(a, parallel) == pytest.approx(0.003)
    # Crossing at the origin with 1 degree: closest approach 0, but 1.4 m out they differ.
    tilted = g.Line(np.zeros(3), np.array([np.sin(np.radians(1)), 0.0, np.cos(np.radians(1))]))
    assert g.line_angle_deg(a, tilted) == pytest.approx(1.0)
    assert g.line_closest_distance(a, tilted) == pytest.approx(0.0, abs=1e-15)
    assert g.line_distance_at(a, tilted, np.array([0.0, 0.0, 1.4])) == pytest.approx(
        1.4 * np.sin(np.radians(1))
    )
    skew = g.Line(np.array([0.0, 0.01, 0.0]), np.array([1.0, 0.0, 0.0]))
    assert g.line_angle_deg(a, skew) == pytest.approx(90.0)
    assert g.line_closest_distance(a, skew) == pytest.approx(0.01)
    with pytest.raises(g.GeometryError):
        g.Line(np.zeros(3), np.zeros(3))
