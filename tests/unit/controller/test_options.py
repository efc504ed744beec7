"""The servo's options from job parameters: off by default, the two adaptive laws."""

from __future__ import annotations

import math

import pytest

from services.controller.jobs.options import servo_options
from vservo.errors import ServoError
from vservo.vs import AdaptiveGain, ApproachGain


def test_off_by_default() -> None:
    assert servo_options({}, 0.5) == (None, None)


def test_broyden_settings() -> None:
    b, a = servo_options({"broyden": True, "broyden_min_step_m": 0.004}, 0.5)
    assert a is None and b is not None
    assert (b.alpha, b.min_step, b.max_condition_growth) == (1.0, 0.004, 100.0)
    with pytest.raises(ServoError, match=r"parameter broyden_alpha must be a number in \[0.01"):
        servo_options({"broyden": True, "broyden_alpha": 0.0}, 0.5)


def test_visp_law_is_s_far_and_the_other_gain_near() -> None:
    _b, a = servo_options({"adaptive": True}, 0.5)
    assert type(a) is AdaptiveGain
    assert a.gain_at_zero == 0.9 and a.gain_at_infinity == 0.5 and a.max_gain == 0.9
    # Halfway between the two factors at adaptive_half_px (15 px).
    assert a.slope_at_zero == pytest.approx(0.4 * math.log(2.0) / 15.0)


def test_approach_law_is_the_other_way_round() -> None:
    _b, a = servo_options(
        {"adaptive": True, "adaptive_law": "approach", "adaptive_half_px": 5.0}, 0.6
    )
    assert isinstance(a, ApproachGain)
    assert a.gain_at_zero == 0.6 and a.gain_at_infinity == 0.9
    assert a.slope_at_zero == pytest.approx(0.3 * math.log(2.0) / 5.0)


def test_an_unknown_law_lists_the_valid_ones() -> None:
    with pytest.raises(ServoError, match=r"adaptive_law must be one of \['visp', 'approach'\]"):
        servo_options({"adaptive": True, "adaptive_law": "fast"}, 0.5)
