"""What every command group shares: the console, the option aliases, the parsers of option
values, the bus to a running cell.

The leading underscore of ``_csv``, ``_bus`` and ``_parse_params`` says "for the command
modules of this package", not "private to this file".
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, TypeVar

import typer
from rich.console import Console

from protocol.bus import Bus
from protocol.keys import CellKeys
from vservo.runtime.env import read_env

__all__ = [
    "CellOpt",
    "Connect",
    "ParamValue",
    "Runs",
    "_bus",
    "_csv",
    "_parse_params",
    "console",
]

T = TypeVar("T")

console = Console(stderr=True)
"""Messages and progress go to stderr; stdout stays for what a script reads (``status --json``)."""

Connect = Annotated[str, typer.Option(help="router endpoint", envvar="VSERVO_CONNECT")]
CellOpt = Annotated[str, typer.Option(help="cell name (key space)", envvar="VSERVO_CELL")]
Runs = Annotated[str, typer.Option()]
"""Where the run directories go (no help text: the commands never had one)."""

ParamValue = float | int | str | bool


def _csv(value: str, cast: Callable[[str], T], flag: str, what: str) -> tuple[T, ...]:
    """A comma-separated option as a tuple, or a clear error naming the flag."""
    try:
        return tuple(cast(v) for v in value.split(","))
    except ValueError:
        raise typer.BadParameter(f"{flag} must be {what}, got {value!r}") from None


def _bus(connect: str, cell: str, sender: str = "cli") -> Bus:
    """A client of the router at ``connect`` (``VSERVO_ZENOH_CONFIG`` applies), in ``cell``."""
    return Bus(read_env().bus_config(connect), CellKeys(cell), sender)


def _parse_params(items: list[str]) -> dict[str, ParamValue]:
    """``KEY=VALUE`` items as a dict; a value is an int, else a float, else true/false, else
    the string itself."""
    out: dict[str, ParamValue] = {}
    for it in items:
        if "=" not in it:
            raise typer.BadParameter(f"parameter {it!r} is not KEY=VALUE")
        k, v = it.split("=", 1)
        val: ParamValue
        try:
            val = int(v)
        except ValueError:
            try:
                val = float(v)
            except ValueError:
                val = {"true": True, "false": False}.get(v.lower(), v)
        out[k] = val
    return out
