"""The adaptive servo factor, alone and in the loop."""

from __future__ import annotations

import numpy as np
import pytest

from tests.unit.vs.stereo_head import servo_point, start_at, stereo
from vservo.vs.gains import AdaptiveGain


def test_adaptive_gain_law() -> None:
    lam = AdaptiveGain(gain_at_zero=0.9, gain_at_infinity=0.3, slope_at_zero=0.05)
    assert lam(0.0) == pytest.approx(0.9)
    assert lam(1e6) == pytest.approx(0.3)
    h = 1e-6
    assert (lam(h) - lam(0.0)) / h == pytest.approx(-0.05, rel=1e-4)
    clipped = AdaptiveGain(gain_at_zero=4.0, gain_at_infinity=0.5, slope_at_zero=1.0, max_gain=1.2)
    assert clipped(0.0) == 1.2 and clipped(1e3) == pytest.approx(0.5)
    const = AdaptiveGain(gain_at_zero=0.5, gain_at_infinity=0.5, slope_at_zero=3.0)
    assert const(10.0) == 0.5


def test_adaptive_gain_in_loop() -> None:
    lam = AdaptiveGain(gain_at_zero=1.0, gain_at_infinity=0.4, slope_at_zero=0.02)
    res, _ = servo_point(
        start_at(np.array([0.5, 0.5, 0.5])),
        model=stereo(),
        eta=1e-5,
        max_cycles=60,
        adaptive_gain=lam,
    )
    assert res.converged
    gains = [c.gain for c in res.cycles if c.applied]
    assert gains[0] < 0.6 and gains[-1] > 0.99  # small far away, large near the goal
    fixed, _ = servo_point(
        start_at(np.array([0.5, 0.5, 0.5])), model=stereo(), eta=1e-5, max_cycles=60, s=0.5
    )
    assert res.n_actuations < fixed.n_actuations
