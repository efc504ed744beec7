"""Errors of the servoing maths; all derive from :class:`vservo.errors.VservoError`."""

from __future__ import annotations

from vservo.errors import CalibrationError, VservoError

__all__ = ["DegenerateSampleSetError", "GeometryError", "PrincipalPlaneError"]


class GeometryError(VservoError, ValueError):
    """A geometric quantity has no finite answer (point on the principal plane, parallel rays,
    degenerate line)."""


class PrincipalPlaneError(GeometryError):
    """``xi = m3 . P`` is ~0: the point lies on the camera's principal plane and has no image."""


class DegenerateSampleSetError(CalibrationError):
    """The 3D samples do not span space (coplanar, collinear or coincident)."""
