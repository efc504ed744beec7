"""The one encode/decode pair of the bus.

MessagePack via msgspec: decoding validates against the message type and raises
:class:`ProtocolError` naming the bad field, so service code only ever sees valid,
finite, correctly-shaped messages.
"""

from __future__ import annotations

import re
from functools import cache
from typing import Any, TypeVar

import msgspec

from protocol.errors import ProtocolError

T = TypeVar("T")

_encoder = msgspec.msgpack.Encoder()
_FIELD = re.compile(r" - at `(?P<path>[^`]+)`$")
_SUBFIELD = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?): ")


@cache
def _decoder(cls: type) -> msgspec.msgpack.Decoder[Any]:
    return msgspec.msgpack.Decoder(cls)


def encode(msg: msgspec.Struct) -> bytes:
    """Serialise one message to MessagePack bytes."""
    return _encoder.encode(msg)


def decode(data: bytes | bytearray | memoryview, cls: type[T]) -> T:
    """Parse ``data`` as a ``cls``; raise :class:`ProtocolError` naming the bad field."""
    try:
        return _decoder(cls).decode(data)  # type: ignore[no-any-return, arg-type]
    except msgspec.ValidationError as exc:
        text = str(exc)
        m = _FIELD.search(text)
        field = m.group("path") if m else "$"
        # Our own validators name the sub-field first ("x[1]: non-finite"); append it.
        sub = _SUBFIELD.match(text)
        if m and sub:
            field = f"{field}.{sub.group('name')}"
        raise ProtocolError(
            f"bad {cls.__name__} payload: {text}", field=field, expected=cls.__name__
        ) from None
    except msgspec.DecodeError as exc:
        raise ProtocolError(
            f"bad {cls.__name__} payload: not MessagePack ({exc})", expected=cls.__name__
        ) from None
