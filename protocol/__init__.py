"""The wire: message types, key expressions and the one encode/decode pair."""

from protocol.codec import decode, encode
from protocol.errors import ProtocolError
from protocol.keys import SERVICES, CellKeys
from protocol.messages import SCHEMA_VERSION

__all__ = ["SCHEMA_VERSION", "SERVICES", "CellKeys", "ProtocolError", "decode", "encode"]
