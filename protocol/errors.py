"""Protocol errors."""

from __future__ import annotations

from vservo.errors import VservoError


class ProtocolError(VservoError, ValueError):
    """A payload could not be decoded into the expected message.

    ``field`` is the JSON-path-like location of the first bad field (``$.header.seq``),
    or ``"$"`` when the payload is not MessagePack at all.
    """

    def __init__(self, message: str, *, field: str = "$", expected: str = "") -> None:
        self.field = field
        self.expected = expected
        super().__init__(message)
