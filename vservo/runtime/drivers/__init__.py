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

from vservo.runtime.drivers.interfaces import (
    ArmDriver,
    CameraDriver,
    DriverContext,
    HeadDriver,
    StereoCapture,
)
from vservo.runtime.drivers.options import convert, option_types, parse_options
from vservo.runtime.drivers.registry import (
    ARM_KIND,
    CAMERA_KIND,
    HEAD_KIND,
    DriverKind,
    UnknownDriverError,
    driver_names,
    load_driver,
    registered,
    resolve_driver,
)

__all__ = [
    "ARM_KIND",
    "CAMERA_KIND",
    "HEAD_KIND",
    "ArmDriver",
    "CameraDriver",
    "DriverContext",
    "DriverKind",
    "HeadDriver",
    "StereoCapture",
    "UnknownDriverError",
    "convert",
    "driver_names",
    "load_driver",
    "option_types",
    "parse_options",
    "registered",
    "resolve_driver",
]
