"""The pseudo-inverse of eq. (12) with its conditioning guard; column restriction."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from tests.unit.vs.synthetic import CENTRE, PROPS, paper_camera
from vservo.errors import (
    SingularJacobianError,
)
from vservo.vs.exceptions import GeometryError
from vservo.vs.linalg import condition_number, pinv, restrict_columns
from vservo.vs.projection import jacobian, stacked_jacobian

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
    if condition_number(J) > 1e6:
        with pytest.raises(SingularJacobianError):
            pinv(J, max_condition=1e6)
        return
    Jp = pinv(J, max_condition=1e6)
    assert Jp.shape == (J.shape[1], J.shape[0])
    ref = np.linalg.pinv(J)
    np.testing.assert_allclose(Jp, ref, atol=1e-9 * np.abs(ref).max())
    if condition_number(J) < 1e4:  # eq. (12) literally squares the condition number
        literal = np.linalg.inv(J.T @ J) @ J.T
        np.testing.assert_allclose(Jp, literal, atol=1e-6 * np.abs(ref).max())


def test_pinv_of_square_is_inverse() -> None:
    M, *_ = paper_camera()
    J2 = restrict_columns(jacobian(M, CENTRE + 0.01), (1, 2))
    assert J2.shape == (2, 2)
    np.testing.assert_allclose(pinv(J2), np.linalg.inv(J2), rtol=1e-12)
    np.testing.assert_allclose(pinv(J2) @ J2, np.eye(2), atol=1e-12)


def test_pinv_stereo_is_left_inverse() -> None:
    M1, *_ = paper_camera((1.4, -0.15, 0.05))
    M2, *_ = paper_camera((1.4, 0.15, 0.05))
    J = stacked_jacobian([M1, M2], CENTRE)
    np.testing.assert_allclose(pinv(J) @ J, np.eye(3), atol=1e-12)


def test_pinv_guards_condition_number() -> None:
    J = np.array([[1.0, 0.0], [0.0, 1e-10], [0.0, 0.0]])
    with pytest.raises(SingularJacobianError, match=r"condition number 1e\+10"):
        pinv(J)
    with pytest.raises(SingularJacobianError, match="condition number inf"):
        pinv(np.array([[1.0, 2.0], [2.0, 4.0]]))
    with pytest.raises(SingularJacobianError, match="fewer measurement rows"):
        pinv(np.ones((2, 3)))
    with pytest.raises(SingularJacobianError, match="non-finite"):
        pinv(np.array([[np.nan, 0.0], [0.0, 1.0]]))
    # The limit is a parameter.
    pinv(J, max_condition=1e11)


def test_restrict_columns() -> None:
    J = np.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(restrict_columns(J, (1, 2)), [[1, 2], [4, 5]])
    with pytest.raises(GeometryError):
        restrict_columns(J, (3,))
    with pytest.raises(GeometryError):
        restrict_columns(J, (1, 1))
