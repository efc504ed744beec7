"""Typed per-driver options: ``--driver-opt KEY=VALUE`` checked against the driver's
``Options`` dataclass (unknown keys refused listing the valid ones, values converted by type).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, Literal, Union

from vservo.errors import ConfigError


def option_types(options_cls: type[Any]) -> dict[str, Any]:
    """Field name -> type of an ``Options`` dataclass (its constructor's fields)."""
    if not (isinstance(options_cls, type) and dataclasses.is_dataclass(options_cls)):
        raise ConfigError(f"{options_cls!r} must be a dataclass to serve as a driver's Options")
    hints = typing.get_type_hints(options_cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(options_cls) if f.init}


def _type_name(tp: Any) -> str:
    return tp.__name__ if isinstance(tp, type) else str(tp).replace("typing.", "")


_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


def convert(text: str, tp: Any) -> Any:
    """``text`` as a value of ``tp``: int, float (finite), bool (true/false, yes/no, on/off,
    1/0), str, ``tuple[T, ...]`` or ``tuple[T1, T2]`` (comma separated), ``Literal[...]``
    of strings, or ``T | None`` (``none`` is None). Raises ValueError, TypeError (``tp``
    unsupported)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is str:
        return text
    if tp is bool:
        low = text.strip().lower()
        if low in _TRUE or low in _FALSE:
            return low in _TRUE
        raise ValueError(f"expected one of {', '.join(_TRUE + _FALSE)}")
    if tp is int:
        return int(text)
    if tp is float:
        x = float(text)
        if not math.isfinite(x):
            raise ValueError("expected a finite number")
        return x
    if origin is tuple:
        parts = [p.strip() for p in text.split(",")] if text.strip() else []
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(convert(p, args[0]) for p in parts)
        if len(parts) != len(args):
            raise ValueError(f"expected {len(args)} comma-separated values, got {len(parts)}")
        return tuple(convert(p, a) for p, a in zip(parts, args, strict=True))
    if origin is Literal and all(isinstance(a, str) for a in args):
        if text not in args:
            raise ValueError(f"expected one of {', '.join(args)}")
        return text
    if origin in (Union, types.UnionType) and len(args) == 2 and type(None) in args:
        inner = args[0] if args[1] is type(None) else args[1]
        return None if text.strip().lower() == "none" else convert(text, inner)
    raise TypeError(f"option type {_type_name(tp)} is not supported (int, float, bool, str,"
                    " tuple, Literal of strings, T | None)")


def parse_options(
    options_cls: type[Any] | None,
    pairs: Sequence[str],
    *,
    what: str = "driver",
    service_defaults: Mapping[str, object] | None = None,
) -> Any:
    """The ``Options`` instance built from ``KEY=VALUE`` ``pairs`` (a later pair overrides
    an earlier one); None when ``options_cls`` is None and no pair is given.

    ``service_defaults`` are typed values the service's own flags supply (the image server's
    ``--noise-sigma``); only those the class declares are used, and a pair overrides them.
    Raises :class:`ConfigError` naming ``what`` for a malformed pair, an unknown key (listing
    the valid ones), a value that does not convert, or a required option left out."""
    given: dict[str, str] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--driver-opt expects KEY=VALUE, got {pair!r}")
        given[key.strip()] = value
    if options_cls is None:
        if given:
            raise ConfigError(
                f"{what} takes no options; got {', '.join(sorted(given))} (drop --driver-opt)"
            )
        return None
    fields = option_types(options_cls)
    unknown = sorted(set(given) - set(fields))
    if unknown:
        raise ConfigError(
            f"{what} has no option {', '.join(map(repr, unknown))}; valid options:"
            f" {', '.join(sorted(fields)) or '(none)'}"
        )
    values: dict[str, Any] = {
        k: v for k, v in (service_defaults or {}).items() if k in fields and k not in given
    }
    for key, text in given.items():
        try:
            values[key] = convert(text, fields[key])
        except ValueError as exc:
            raise ConfigError(
                f"{what}: option {key}={text!r} is not a valid {_type_name(fields[key])}: {exc}"
            ) from None
        except TypeError as exc:
            raise ConfigError(f"{what}: {exc}") from None
    required = [
        f.name for f in dataclasses.fields(options_cls)
        if f.init and f.name not in values
        and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    if required:
        raise ConfigError(
            f"{what} needs option {', '.join(required)}: pass"
            f" {' '.join(f'--driver-opt {k}=VALUE' for k in required)}"
        )
    try:
        return options_cls(**values)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{what}: {exc}") from None
