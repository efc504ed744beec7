"""Job parameters: THE one place they are read, type-checked and range-checked.

A job request carries ``params`` as a flat name -> int | float | str | bool map (the CLI's
``-p key=value``). Each reader takes the map, the parameter's name and its default, and
returns a typed value or raises :class:`ServoError` naming the parameter, what it must be
and what it got (``parameter s must be a number in [0.01, 2.0], got 3``), so the caller
learns how to fix the request before the arm moves.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TypeVar

from vservo.errors import ServoError

__all__ = [
    "ParamValue",
    "Params",
    "bool_param",
    "choice_param",
    "float_param",
    "grid_param",
    "int_param",
    "str_param",
]

ParamValue = float | int | str | bool
Params = dict[str, ParamValue]
"""A job's parameters as they come over the wire (``JobRequest.params``)."""

T = TypeVar("T", int, str)


def int_param(params: Mapping[str, ParamValue], name: str, default: int, lo: int, hi: int) -> int:
    """An integer in [lo, hi] (a bool is not an integer here)."""
    v = params.get(name, default)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ServoError(f"parameter {name} must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def float_param(
    params: Mapping[str, ParamValue], name: str, default: float, lo: float, hi: float
) -> float:
    """A number in [lo, hi]; an integer is taken as a number, NaN is never in range."""
    v = params.get(name, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= float(v) <= hi:
        raise ServoError(f"parameter {name} must be a number in [{lo}, {hi}], got {v!r}")
    return float(v)


def bool_param(params: Mapping[str, ParamValue], name: str, default: bool) -> bool:
    """True or false, nothing else (not 0/1, not "yes")."""
    v = params.get(name, default)
    if not isinstance(v, bool):
        raise ServoError(f"parameter {name} must be true or false, got {v!r}")
    return v


def choice_param(
    params: Mapping[str, ParamValue],
    name: str,
    default: T,
    choices: Sequence[T],
    hint: str = "",
) -> T:
    """One of ``choices`` (returned as the choice itself: 8.0 for 8 gives 8).

    ``hint`` is added to the message after the choices, e.g. ``" (or give nx, ny, nz)"``.
    """
    v = params.get(name, default)
    for c in choices:
        # 8.0 matches 8 (a float that is an integer), but neither True nor "8" does.
        same_kind = type(v) is type(c) or (isinstance(c, int) and type(v) is float)
        if same_kind and v == c:
            return c
    raise ServoError(f"parameter {name} must be one of {list(choices)}{hint}, got {v!r}")


def str_param(params: Mapping[str, ParamValue], name: str, default: str) -> str:
    """A non-empty string (a path, a name)."""
    v = params.get(name, default)
    if not isinstance(v, str) or not v:
        raise ServoError(f"parameter {name} must be a non-empty string, got {v!r}")
    return v


def grid_param(
    params: Mapping[str, ParamValue], defaults: tuple[int, int, int], hi: int
) -> tuple[int, int, int]:
    """The grid ``nx``, ``ny``, ``nz``, each an integer in [1, hi]."""
    nx, ny, nz = (
        int_param(params, axis, d, 1, hi)
        for axis, d in zip(("nx", "ny", "nz"), defaults, strict=True)
    )
    return nx, ny, nz
