"""Command-line flags derived from a service's config dataclass.

The dataclass is the only place a setting's default is written: a field made with
:func:`flag` becomes ``--field-name`` (type from the annotation, default from the field,
help from the metadata); fields made without it are settings with no flag. Supported
annotations: ``str``, ``int``, ``float``, ``str | None`` (a value), ``bool`` (a switch:
``--name`` when the default is False, ``--no-name`` when it is True) and ``list[str]``
(repeatable; each use appends one value).

    @dataclass(frozen=True)
    class ImageConfig:
        fps: float = flag(10.0, help="stereo stream rate (0: on request)")

    parser = config_parser("image_server", "Image server ...", ImageConfig)
    cfg = config_from_args(ImageConfig, parser.parse_args())
"""

from __future__ import annotations

import argparse
import dataclasses
import typing
from collections.abc import Callable
from typing import Any, TypeVar

from vservo.runtime.service import base_parser

__all__ = ["FLAG", "FlagSpec", "add_flags", "config_from_args", "config_parser", "flag"]

C = TypeVar("C")
FLAG = "vservo.flag"
"""Key of a field's metadata that makes it a flag."""


@dataclasses.dataclass(frozen=True)
class FlagSpec:
    help: str | None = None
    name: str | None = None
    """The flag as typed, when it is not ``--`` and the field name with dashes."""
    metavar: str | None = None
    choices: tuple[str, ...] | None = None


def flag(
    default: Any = dataclasses.MISSING,
    *,
    default_factory: Callable[[], Any] | None = None,
    help: str | None = None,
    name: str | None = None,
    metavar: str | None = None,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """A dataclass field that is also a command-line flag (see the module docstring)."""
    meta = {FLAG: FlagSpec(help=help, name=name, metavar=metavar, choices=choices)}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    if default is dataclasses.MISSING:
        raise TypeError("flag() needs a default or a default_factory")
    return dataclasses.field(default=default, metadata=meta)


def _flag_fields(cls: type) -> list[tuple[dataclasses.Field[Any], FlagSpec, Any]]:
    hints = typing.get_type_hints(cls)
    return [
        (f, f.metadata[FLAG], hints[f.name]) for f in dataclasses.fields(cls) if FLAG in f.metadata
    ]


def _default(f: dataclasses.Field[Any]) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


def add_flags(parser: argparse.ArgumentParser, cls: type) -> argparse.ArgumentParser:
    """Add a flag to ``parser`` for each :func:`flag` field of the dataclass ``cls``."""
    for f, spec, typ in _flag_fields(cls):
        dashed = "--" + f.name.replace("_", "-")
        kw: dict[str, Any] = {"dest": f.name}
        if spec.help is not None:
            kw["help"] = spec.help
        if spec.metavar is not None:
            kw["metavar"] = spec.metavar
        if spec.choices is not None:
            kw["choices"] = list(spec.choices)
        default = _default(f)
        if typ is bool:
            if default:
                parser.add_argument(spec.name or "--no-" + dashed[2:], action="store_false", **kw)
            else:
                parser.add_argument(spec.name or dashed, action="store_true", **kw)
        elif typ == list[str]:
            # None, not the list: argparse appends to its default in place.
            parser.add_argument(spec.name or dashed, action="append", default=None, **kw)
        elif typ in (str, int, float):
            parser.add_argument(spec.name or dashed, type=typ, default=default, **kw)
        elif typ == str | None:
            parser.add_argument(spec.name or dashed, type=str, default=default, **kw)
        else:
            raise TypeError(f"{cls.__name__}.{f.name}: no flag for type {typ!r}")
    return parser


def config_parser(name: str, description: str, cls: type) -> argparse.ArgumentParser:
    """A service's parser: the common flags (:func:`~vservo.runtime.service.base_parser`)
    and those of its config dataclass."""
    return add_flags(base_parser(name, description), cls)


def config_from_args(cls: type[C], args: argparse.Namespace, **derived: Any) -> C:
    """An instance of the dataclass ``cls`` from the values of its flags in ``args``;
    ``derived`` gives the fields computed from them (or from elsewhere)."""
    values: dict[str, Any] = {}
    for f, _spec, typ in _flag_fields(cls):
        value = getattr(args, f.name)
        if typ == list[str] and value is None:
            value = []
        values[f.name] = value
    return cls(**values, **derived)
