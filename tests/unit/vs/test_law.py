"""Eqs. (1) and (10), and how the servoing factor s shapes convergence (Table 2)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.unit.vs.stereo_head import servo_point, start_at, stereo
from vservo.errors import (
    ServoError,
)
from vservo.vs.law import control_law, overshoot_detected, transition_add
from vservo.vs.records import ServoOutcome


def test_control_law_is_eq10() -> None:
    Jp = np.array([[1.0, 2.0], [0.0, -1.0], [3.0, 0.5]])
    q, q_star = np.array([10.0, 20.0]), np.array([13.0, 16.0])
    np.testing.assert_allclose(control_law(Jp, q, q_star, 0.5, 1.0), 0.5 * Jp @ (q_star - q))
    assert np.array_equal(control_law(Jp, q, q_star, 0.5, 5.0), np.zeros(3))  # ||e|| = 5
    with pytest.raises(ServoError):
        control_law(Jp, q, np.zeros(3), 0.5, 1.0)


def test_transition_add_is_eq1() -> None:
    np.testing.assert_array_equal(transition_add(np.ones(3), np.arange(3.0)), [1, 2, 3])


def test_gain_half_decreases_error_geometrically() -> None:
    res, _ = servo_point(
        start_at(np.array([0.5, -0.5, 0.5])), model=stereo(), s=0.5, eta=1e-5, max_cycles=60
    )
    assert res.converged
    e = res.error_norms
    ratios = e[1:] / e[:-1]
    assert np.all((ratios > 0.4) & (ratios < 0.6))
    np.testing.assert_allclose(ratios[3:], 0.5, atol=0.01)
    assert not overshoot_detected(res.cycles)


def test_gain_one_nearly_done_in_one_step() -> None:
    res, _ = servo_point(
        start_at(np.array([0.5, 0.5, -0.5])), model=stereo(), s=1.0, eta=1e-5, max_cycles=20
    )
    e = res.error_norms
    assert res.converged and res.n_actuations <= 5
    # Gauss-Newton: only the linearisation error of the first step remains, and it shrinks
    # quadratically from there.
    assert e[1] < 0.15 * e[0]
    assert e[2] < 0.05 * e[1]


@pytest.mark.parametrize("s", [2.5, 3.0])
def test_gain_above_two_oversteers_and_diverges(s: float) -> None:
    res, _ = servo_point(
        start_at(np.array([0.3, 0.4, -0.2])),
        model=stereo(),
        s=s,
        eta=1e-3,
        max_cycles=60,
        divergence_ratio=5.0,
    )
    assert not res.converged and res.status is ServoOutcome.DIVERGED
    assert "diverging" in res.reason and "s = " in res.reason
    assert overshoot_detected(res.cycles)
    e = res.error_norms
    assert e[-1] > 5.0 * e[0]


def test_gain_just_above_two_oscillates_without_converging() -> None:
    # Near s = 2 the linear error factor 1 - s = -1.2 is balanced by the projection's
    # curvature: a bounded period-2 oscillation around the goal instead of a run-away.
    res, _ = servo_point(
        start_at(np.array([0.3, 0.4, -0.2])),
        model=stereo(),
        s=2.2,
        eta=1e-3,
        max_cycles=60,
        divergence_ratio=5.0,
    )
    assert res.status is ServoOutcome.MAX_CYCLES and not res.converged
    assert overshoot_detected(res.cycles, min_error=1.0)
    assert res.error_norms.min() > 10.0


def test_gain_between_one_and_two_oversteers_but_converges() -> None:
    res, _ = servo_point(
        start_at(np.array([0.3, 0.4, -0.2])), model=stereo(), s=1.5, eta=1e-4, max_cycles=60
    )
    assert res.converged
    assert overshoot_detected(res.cycles, min_error=1e-3)
