"""Job parameters: each reader accepts what it should and names the parameter and the
valid range when it refuses."""

from __future__ import annotations

import math

import pytest

from services.controller.jobs.params import (
    bool_param,
    choice_param,
    float_param,
    grid_param,
    int_param,
    str_param,
)
from vservo.errors import ServoError, VservoError


def test_defaults_apply_only_when_the_parameter_is_absent() -> None:
    assert int_param({}, "n", 7, 1, 10) == 7 and int_param({"n": 3}, "n", 7, 1, 10) == 3
    assert float_param({}, "s", 0.5, 0.0, 1.0) == 0.5
    assert float_param({"s": 1}, "s", 0.5, 0.0, 1.0) == 1.0  # an integer is a number
    assert bool_param({}, "b", True) is True and bool_param({"b": False}, "b", True) is False
    assert str_param({"p": "a.json"}, "p", "d.json") == "a.json"
    assert choice_param({}, "law", "visp", ("visp", "approach")) == "visp"


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (0, r"parameter n must be an integer in \[1, 10\], got 0"),
        (11, r"in \[1, 10\], got 11"),
        (2.0, r"got 2.0"),
        (True, r"got True"),
        ("3", r"got '3'"),
    ],
)
def test_int_refusals(value: object, match: str) -> None:
    with pytest.raises(ServoError, match=match):
        int_param({"n": value}, "n", 5, 1, 10)  # type: ignore[dict-item]


@pytest.mark.parametrize("value", [-0.1, 1.5, math.nan, math.inf, False, "0.5"])
def test_float_refusals(value: object) -> None:
    with pytest.raises(ServoError, match=r"parameter s must be a number in \[0.0, 1.0\], got"):
        float_param({"s": value}, "s", 0.5, 0.0, 1.0)  # type: ignore[dict-item]


@pytest.mark.parametrize("value", [1, 0, "true", "yes"])
def test_bool_refusals(value: object) -> None:
    with pytest.raises(ServoError, match="parameter b must be true or false, got"):
        bool_param({"b": value}, "b", False)  # type: ignore[dict-item]


def test_choices_match_their_kind_and_the_message_lists_them() -> None:
    assert choice_param({"n": 8.0}, "n", 45, [8, 45, 225]) == 8
    assert type(choice_param({"n": 8.0}, "n", 45, [8, 45, 225])) is int
    for bad in (True, 7, "8", 8.5):
        with pytest.raises(ServoError, match=r"parameter n must be one of \[8, 45, 225\] \(hint\)"):
            choice_param({"n": bad}, "n", 45, [8, 45, 225], hint=" (hint)")  # type: ignore[dict-item]
    with pytest.raises(ServoError, match=r"law must be one of \['visp', 'approach'\], got 'x'"):
        choice_param({"law": "x"}, "law", "visp", ("visp", "approach"))


def test_strings_must_be_non_empty_strings() -> None:
    for bad in ("", 3, False):
        with pytest.raises(ServoError, match="parameter p must be a non-empty string"):
            str_param({"p": bad}, "p", "d.json")  # type: ignore[dict-item]


def test_grid_reads_three_axes_with_their_defaults() -> None:
    assert grid_param({"ny": 9}, (3, 5, 3), 25) == (3, 9, 3)
    with pytest.raises(ServoError, match=r"parameter nz must be an integer in \[1, 25\], got 26"):
        grid_param({"nz": 26}, (3, 5, 3), 25)


def test_refusals_are_vservo_errors() -> None:
    # The controller answers every VservoError with the message (and stops the arm).
    assert issubclass(ServoError, VservoError)
