"""The hand tip's perspective correction (vservo.vs.perspective) on a synthetic stereo head."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from tests.unit.vs.stereo_head import BASELINE, HEAD, PROPS, camera, stereo
from tests.unit.vs.synthetic import CENTRE
from vservo.vs.lines import triangulate
from vservo.vs.perspective import MAX_CORRECTION_PX, midpoint_correction_px
from vservo.vs.projection import project


def _fingers(yaw_deg: float, half_gap_m: float, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two finger ends, ``half_gap_m`` either side of ``at`` along the opening
    direction, which is turned by ``yaw_deg`` from the baseline (base y) about the vertical."""
    a = np.radians(yaw_deg)
    d = np.array([-np.sin(a), np.cos(a), 0.0])
    return at - half_gap_m * d, at + half_gap_m * d


def _ends_px(Ms: list[np.ndarray], Xa: np.ndarray, Xb: np.ndarray) -> list[np.ndarray]:
    return [np.array([project(M, Xa), project(M, Xb)]) for M in Ms]


def _depth_error_mm(Ms: list[np.ndarray], q: list[np.ndarray], truth: np.ndarray) -> float:
    return float(1e3 * np.linalg.norm(triangulate(Ms, np.array(q)) - truth))


@PROPS
@given(
    yaw=st.floats(-30.0, 30.0),
    half_gap=st.floats(0.010, 0.045),
    offset=st.tuples(*[st.floats(-0.1, 0.1)] * 3),
)
def test_the_corrected_midpoints_are_the_images_of_the_3d_midpoint(
    yaw: float, half_gap: float, offset: tuple[float, float, float]
) -> None:
    Ms = stereo()
    at = CENTRE + np.array(offset)
    Xa, Xb = _fingers(yaw, half_gap, at)
    ends = _ends_px(Ms, Xa, Xb)
    corr = midpoint_correction_px(Ms, ends)
    assert corr is not None
    for k, M in enumerate(Ms):
        np.testing.assert_allclose(ends[k].mean(axis=0) + corr[k], project(M, at), atol=1e-6)


def test_without_it_the_image_midpoints_put_the_tip_off_in_depth_and_with_it_not() -> None:
    """The effect the correction removes is there (a stereo error of tenths of a mm at a
    yawed hand), and removed, also with calibrated matrices that are 1 % off."""
    Ms = stereo()
    at = CENTRE.copy()
    Xa, Xb = _fingers(25.0, 0.045, at)
    ends = _ends_px(Ms, Xa, Xb)
    naive = [e.mean(axis=0) for e in ends]
    assert _depth_error_mm(Ms, naive, at) > 0.2
    # A calibration a few mm and a few tenths of a degree off (cameras 5 mm, aim 10 mm).
    side = np.array([0.0, BASELINE / 2, 0.0])
    M_est = [
        camera(
            HEAD + s * side + np.array([0.005, -0.004, 0.003]),
            target=CENTRE + np.array([0.0, 0.01, -0.008]),
        )
        for s in (-1.0, 1.0)
    ]
    corr = midpoint_correction_px(M_est, ends)
    assert corr is not None
    fixed = [naive[k] + corr[k] for k in range(2)]
    assert _depth_error_mm(Ms, fixed, at) < 0.1 * _depth_error_mm(Ms, naive, at)


def test_no_correction_for_ends_that_do_not_triangulate_or_are_not_one_pair() -> None:
    Ms = stereo()
    Xa, Xb = _fingers(0.0, 0.03, CENTRE)
    ends = _ends_px(Ms, Xa, Xb)
    assert midpoint_correction_px(Ms, [ends[0], ends[1][:1]]) is None  # wrong shape
    bad = [ends[0].copy(), ends[1].copy()]
    bad[1][0, 0] = np.nan
    assert midpoint_correction_px(Ms, bad) is None
    # One camera's ends far from the other's (a wrong finger pair): the correction would be
    # far larger than any perspective effect.
    far = [ends[0], ends[1] + np.array([[0.0, 0.0], [60.0, 40.0]])]
    corr = midpoint_correction_px(Ms, far)
    assert corr is None or float(np.abs(corr).max()) <= MAX_CORRECTION_PX
    # Two identical cameras (a corrupt calibration): nothing triangulates; no correction,
    # no exception (the servo then refuses the calibration for its singular Jacobian).
    twin = [Ms[0], Ms[0]]
    assert midpoint_correction_px(twin, [ends[0], ends[0]]) is None


def test_detection_errors_of_the_ends_do_not_enter_the_correction() -> None:
    """Ends found a few tenths of a px off, not on one epipolar geometry (the detector's
    and the calibration's errors): the correction stays the perspective effect alone, so
    Q keeps an error the servo can remove (against the measured ends it stalled)."""
    Ms = stereo()
    Xa, Xb = _fingers(20.0, 0.04, CENTRE)
    ends = _ends_px(Ms, Xa, Xb)
    clean = midpoint_correction_px(Ms, ends)
    noisy = [
        ends[0] + np.array([[0.0, 0.3], [0.1, 0.3]]),
        ends[1] - np.array([[0.0, 0.3], [0.0, 0.3]]),
    ]
    corr = midpoint_correction_px(Ms, noisy)
    assert clean is not None and corr is not None
    assert float(np.abs(clean).max()) > 0.05
    assert float(np.abs(corr - clean).max()) < 0.01
