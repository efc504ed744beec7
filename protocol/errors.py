"""The error root of the whole project, and the protocol's own error.

The root lives here, at the bottom layer, so that every layer above can derive from it
without ``protocol`` importing anything of the project.
"""

from __future__ import annotations


class VservoError(Exception):
    """Root of all deliberate vservo errors; callers catch it to tell refusals from bugs."""

class ProtocolError(VservoError, ValueError):
    """A payload could not be decoded into the expected message.

    ``field`` is the JSON-path-like location of the first bad field (``$.header.seq``),
    or ``"$"`` when the payload is not MessagePack at all.
    """

    def __init__(self, message: str, *, field: str = "$", expected: str = "") -> None:
        self.field = field
        self.expected = expected
        super().__init__(message)
