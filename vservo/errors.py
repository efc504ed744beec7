"""One root for every error vservo raises on purpose.

Each error says what went wrong and how to fix it; callers catch :class:`VservoError`
to tell our own refusals from bugs.
"""

from __future__ import annotations

from protocol.errors import ProtocolError, VservoError

__all__ = [
    "CalibrationError",
    "ConfigError",
    "DriverError",
    "GraspError",
    "InspectionError",
    "ProtocolError",
    "ServoError",
    "SingularJacobianError",
    "UnknownNameError",
    "VservoError",
]


class ConfigError(VservoError):
    """A flag, file or environment value is missing or invalid."""


class CalibrationError(VservoError):
    """Calibration cannot be computed or loaded (too few samples, degenerate set, bad file)."""


class SingularJacobianError(VservoError):
    """An image Jacobian is (numerically) singular; the servo step cannot be computed."""


class ServoError(VservoError):
    """A servo task failed: no convergence, lost feature, dead peer."""


class DriverError(VservoError):
    """A hardware (or simulated) driver refused or failed a request."""


class GraspError(VservoError):
    """An object cannot be grasped (no free approach, wider than the jaws open) or was not
    held (the jaws closed on nothing, the object not seen lifted)."""


class UnknownNameError(VservoError, KeyError):
    """A name (driver, job, experiment) is not registered; the message lists the valid ones."""

    def __init__(self, kind: str, name: str, valid: list[str] | tuple[str, ...]) -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        super().__init__(f"unknown {kind} {name!r}; valid names: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would quote the whole message otherwise
        return str(self.args[0])


class InspectionError(VservoError):
    """The held object could not be inspected (fingers not found, the object left the view,
    no region between the fingers) or its shape matches no hole clearly enough."""
