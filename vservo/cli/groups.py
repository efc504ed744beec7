"""Option groups: a frozen dataclass whose fields are typer options, shared by commands.

Several commands take the same run of options (the Section-10 experiments: camera, noise,
time scale, recording, ...). Declared once as a dataclass whose field annotations are the
``Annotated`` typer options, a command takes the whole run as one parameter whose default is
an instance (the command's own defaults)::

    @experiment_app.command("table3")
    @option_groups
    def table3(trials: Trials = 6, run: RunOptions = RunOptions(camera="wide")) -> None: ...

``--trials``, ``--camera``, ``--noise-sigma``, ... are then options of ``table3`` in that
order, and ``run`` arrives rebuilt from them.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import typing
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["option_groups"]

R = TypeVar("R")


def _is_group(default: object) -> bool:
    return dataclasses.is_dataclass(default) and not isinstance(default, type)


def option_groups(command: Callable[..., R]) -> Callable[..., R]:
    """``command`` with each parameter whose default is a dataclass instance spread, in place,
    into one option per field (defaults from that instance, annotations from the dataclass).

    Apply it below ``@app.command()``: typer reads the spread signature.
    """
    sig = inspect.signature(command, eval_str=True)
    params: list[inspect.Parameter] = []
    groups: dict[str, tuple[type[Any], tuple[str, ...]]] = {}
    for p in sig.parameters.values():
        if not _is_group(p.default):
            params.append(p)
            continue
        cls = type(p.default)
        hints = typing.get_type_hints(cls, include_extras=True)
        fields = tuple(f.name for f in dataclasses.fields(cls))
        # A field named like another parameter (or another group's field) would be one
        # option with two meanings: refuse it when the module loads.
        taken = (set(sig.parameters) - {p.name}) | {q.name for q in params}
        if clash := taken & set(fields):
            raise TypeError(f"{command.__name__}: {cls.__name__} repeats {sorted(clash)}")
        params += [
            inspect.Parameter(n, p.kind, default=getattr(p.default, n), annotation=hints[n])
            for n in fields
        ]
        groups[p.name] = (cls, fields)

    @functools.wraps(command)
    def spread(**options: Any) -> R:
        for name, (cls, fields) in groups.items():
            options[name] = cls(**{n: options.pop(n) for n in fields})
        return command(**options)

    spread.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]
    return spread
