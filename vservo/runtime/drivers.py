"""Abstract drivers: what a service loop sees of the hardware (or of the simulator).

A service never imports MuJoCo or a vendor SDK; it loads a driver by name (``--driver sim``
by default) with :func:`load_driver`. A real-robot adapter is a package of its own: it
implements one of these classes and registers it by an entry point in its pyproject.toml::

    [project.entry-points."vservo.arm_drivers"]
    staubli = "vservo_staubli.arm:StaubliArm"

(groups ``vservo.arm_drivers``, ``vservo.head_drivers``, ``vservo.cameras``), or is named
directly as ``--driver vservo_staubli.arm:StaubliArm``. Only the chosen driver's module is
imported, so a vendor SDK is needed only where that driver runs. A driver may declare its
settings as a dataclass, ``Options``; ``--driver-opt KEY=VALUE`` pairs are checked and
converted against it and the instance reaches the driver as ``ctx.options``. docs/drivers.md
is the guide.

Drivers report in the arm's base frame, SI units. They are called from several service
threads and must be thread-safe.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
import threading
import types
import typing
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Any, ClassVar, Generic, Literal, TypeVar, Union

import numpy as np

from protocol.bus import Bus
from protocol.messages import ArmState, HeadState
from vservo.errors import ConfigError, UnknownNameError


@dataclass
class DriverContext:
    """What a driver's constructor receives."""

    bus: Bus
    """The cell's bus: the simulated drivers talk to the simulated world over it; a real
    driver ignores it."""
    options: Any = None
    """An instance of the driver class's ``Options`` dataclass, checked and converted from
    ``--driver-opt`` pairs by :func:`load_driver`; None when the class declares none."""


class ArmDriver(ABC):
    """The arm's control unit: Cartesian moves of the hand tip, gripper, state."""

    Options: ClassVar[type[Any] | None] = None
    """The driver's settings, a dataclass (see :func:`parse_options`); None: it takes none."""

    @abstractmethod
    def state(self) -> ArmState:
        """The latest measured state; raises DriverError if none has arrived yet."""

    @abstractmethod
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo (6,), hi (6,)) in radians."""

    @abstractmethod
    def solve(self, p_tip_base_m: np.ndarray, quat_tip_base: np.ndarray) -> np.ndarray:
        """Joint angles (6,) that put the hand tip at ``p_tip_base_m`` (3,) with orientation
        ``quat_tip_base`` (4,) (w, x, y, z), from the current joints; nothing moves.

        Raises DriverError if the pose is unreachable."""

    @abstractmethod
    def condition(self, q_rad: np.ndarray) -> float:
        """Condition number of the arm Jacobian at ``q_rad`` (6,) (singularity measure)."""

    @abstractmethod
    def move_to(self, p_tip_base_m: np.ndarray, quat_tip_base: np.ndarray, speed_m_s: float,
                accel_m_s2: float, lease_ms: int = 0) -> None:
        """Start a motion of the hand tip to ``p_tip_base_m`` with ``quat_tip_base``, whose
        peak speed and acceleration stay within the limits; returns once under way.

        ``lease_ms`` > 0: the motion is halted by the robot controller itself when
        :meth:`keepalive` is not called for that long (the driver process died).
        Raises DriverError if the pose is unreachable."""

    def keepalive(self) -> None:  # noqa: B027 - optional: only leased motions need it
        """The commanding side is alive: pass it on to the robot controller's watchdog."""

    @abstractmethod
    def wait_settled(self, timeout_s: float, cancel: threading.Event) -> int:
        """Block until the current motion has settled; return the settle stamp (ns).

        Raises DriverError on timeout or when ``cancel`` is set (a stop)."""

    @abstractmethod
    def stop(self) -> None:
        """Halt now and hold the current position."""

    @abstractmethod
    def set_gripper(self, width_m: float) -> None:
        """Start moving the fingers to an opening of ``width_m``."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the hardware."""


class HeadDriver(ABC):
    """The stereo head: pan, tilt, vergence, and per camera zoom and focus."""

    Options: ClassVar[type[Any] | None] = None
    """The driver's settings, a dataclass (see :func:`parse_options`); None: it takes none."""

    @abstractmethod
    def state(self) -> HeadState: ...

    @abstractmethod
    def limits(self) -> dict[str, tuple[float, float]]:
        """Ranges per axis: pan_rad, tilt_rad, vergence_rad, focal_length_m,
        focus_distance_m."""

    @abstractmethod
    def command(
        self,
        pan_rad: float,
        tilt_rad: float,
        vergence_rad: float,
        focal_length_m: tuple[float, float],
        focus_distance_m: tuple[float, float],
    ) -> None:
        """Start moving every axis to its set-point."""

    @abstractmethod
    def wait_settled(self, timeout_s: float) -> int:
        """Block until the head has settled; return the settle stamp (ns)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the hardware."""


@dataclass
class StereoCapture:
    """Two monochrome images taken at one instant ``stamp_ns``; ``head`` is the head state
    at that instant when the camera knows it (else the service fills in the head stream's)."""

    left: np.ndarray
    """(H, W) uint8"""
    right: np.ndarray
    """(H, W) uint8"""
    stamp_ns: int
    head: HeadState | None = None


class CameraDriver(ABC):
    """The stereo pair (synchronised) and the overhead colour camera."""

    Options: ClassVar[type[Any] | None] = None
    """The driver's settings, a dataclass (see :func:`parse_options`); None: it takes none."""

    @abstractmethod
    def grab_stereo(self, not_before_ns: int, timeout_s: float) -> StereoCapture:
        """A stereo pair captured no earlier than ``not_before_ns``; DriverError on time-out."""

    @abstractmethod
    def grab_overhead(self, not_before_ns: int, timeout_s: float) -> tuple[np.ndarray, int]:
        """(image (H, W, 3) uint8 RGB, capture stamp ns)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the hardware."""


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
            f" {base.__module__}.{base.__qualname__}; derive the driver from it"
        )
    if inspect.isabstract(obj):
        missing = ", ".join(sorted(getattr(obj, "__abstractmethods__", ())))
        raise ConfigError(f"{what} ({ep.value}) does not implement {missing}")
    return typing.cast("type[D]", obj)


def _dist_name(ep: EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return str(dist.name) if dist is not None else "?"


# ---------------------------------------------------------------- options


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
