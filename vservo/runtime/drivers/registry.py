"""Finding a driver: a name registered by entry point, or ``package.module:Class``;
constructing it with its checked options. Only the chosen driver's module is imported.
"""

from __future__ import annotations

import inspect
import re
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Any, Generic, TypeVar

from protocol.bus import Bus
from vservo.errors import ConfigError, UnknownNameError
from vservo.runtime.drivers.interfaces import ArmDriver, CameraDriver, DriverContext, HeadDriver
from vservo.runtime.drivers.options import parse_options

D = TypeVar("D")


@dataclass(frozen=True)
class DriverKind(Generic[D]):
    """One kind of driver: its name in messages, its entry-point group, its interface."""

    label: str
    group: str
    base: type
    """The interface, an ABC; ``D`` is its type (``type[D]`` would refuse an abstract class)."""


ARM_KIND = DriverKind[ArmDriver]("arm", "vservo.arm_drivers", ArmDriver)
HEAD_KIND = DriverKind[HeadDriver]("head", "vservo.head_drivers", HeadDriver)
CAMERA_KIND = DriverKind[CameraDriver]("camera", "vservo.cameras", CameraDriver)

_SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


class UnknownDriverError(UnknownNameError):
    """``--driver NAME`` names no registered driver; says how to register one."""

    def __init__(self, kind: DriverKind[Any], name: str, valid: Sequence[str]) -> None:
        super().__init__(f"{kind.label} driver", name, list(valid))
        hint = "" if valid else " (none registered: is vservo installed? pip install -e .)"
        self.args = (
            f"{self.args[0]}{hint}; register a driver under the entry-point group"
            f" {kind.group!r} of its package's pyproject.toml"
            f" ([project.entry-points.\"{kind.group}\"] {name} = \"mypkg.module:Class\") and"
            f" install the package, or pass --driver package.module:Class (docs/drivers.md)",
        )


def registered(kind: DriverKind[Any]) -> dict[str, list[EntryPoint]]:
    """The entry points of ``kind.group`` by name (several when packages collide); nothing
    is imported."""
    found: dict[str, list[EntryPoint]] = {}
    for ep in entry_points(group=kind.group):
        if all(other.value != ep.value for other in found.get(ep.name, [])):
            found.setdefault(ep.name, []).append(ep)
    return found


def driver_names(kind: DriverKind[Any]) -> list[str]:
    """The registered names of ``kind``, sorted."""
    return sorted(registered(kind))


def resolve_driver(kind: DriverKind[D], spec: str) -> type[D]:
    """The driver class ``spec`` names: a registered name or ``package.module:Class``.

    Imports only that class's module. Raises :class:`UnknownDriverError` for an unknown
    name, :class:`ConfigError` when the module fails to import or the class is not a
    concrete subclass of ``kind.base``."""
    if ":" in spec:
        if not _SPEC.match(spec):
            raise ConfigError(
                f"--driver {spec!r}: expected a registered name ({', '.join(driver_names(kind))})"
                " or package.module:Class"
            )
        ep = EntryPoint(name=spec, value=spec, group=kind.group)
    else:
        eps = registered(kind)
        if spec not in eps:
            raise UnknownDriverError(kind, spec, list(eps))
        if len(eps[spec]) > 1:
            owners = ", ".join(sorted(f"{_dist_name(e)}: {e.value}" for e in eps[spec]))
            raise ConfigError(
                f"{kind.label} driver {spec!r} is registered by several packages ({owners});"
                " uninstall one, or pass --driver package.module:Class"
            )
        ep = eps[spec][0]
    what = f"{kind.label} driver {spec!r}"
    try:
        obj = ep.load()
    except ModuleNotFoundError as exc:
        if exc.name is not None and ep.module.startswith(exc.name):
            raise ConfigError(
                f"{what}: no module {exc.name!r}; is the adapter package installed (or on"
                " PYTHONPATH)?"
            ) from exc
        raise ConfigError(
            f"{what} needs {exc.name!r}, which is not installed; install the adapter's"
            " optional extra for its SDK (e.g. pip install 'mypkg[sdk]')"
        ) from exc
    except ImportError as exc:
        raise ConfigError(f"{what}: {ep.module!r} failed to import ({exc})") from exc
    except AttributeError as exc:
        raise ConfigError(f"{what}: {ep.module!r} has no {ep.attr!r} ({exc})") from exc
    base = kind.base
    if not (isinstance(obj, type) and issubclass(obj, base)):
        raise ConfigError(
            f"{what} is {ep.value}, which is not a subclass of"
            f" vservo.runtime.drivers.{base.__qualname__}; derive the driver from it"
        )
    if inspect.isabstract(obj):
        missing = ", ".join(sorted(getattr(obj, "__abstractmethods__", ())))
        raise ConfigError(f"{what} ({ep.value}) does not implement {missing}")
    return typing.cast("type[D]", obj)


def _dist_name(ep: EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return str(dist.name) if dist is not None else "?"


def load_driver(
    kind: DriverKind[D],
    spec: str,
    bus: Bus,
    options: Sequence[str] = (),
    *,
    service_defaults: Mapping[str, object] | None = None,
) -> D:
    """Resolve ``spec`` (:func:`resolve_driver`), check its ``--driver-opt`` pairs against
    its ``Options`` (:func:`parse_options`) and construct it with the options in its
    :class:`DriverContext`."""
    cls = resolve_driver(kind, spec)
    opts = parse_options(
        getattr(cls, "Options", None),
        options,
        what=f"{kind.label} driver {spec!r}",
        service_defaults=service_defaults,
    )
    factory: Any = cls
    driver: D = factory(DriverContext(bus, opts))
    return driver
