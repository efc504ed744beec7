"""Typed messages of the vservo bus: the base every message family builds on.

Every message is a ``msgspec.Struct`` encoded as MessagePack; decoding validates types,
shapes and finiteness, so a malformed payload never reaches service logic (see
:mod:`protocol.codec`). Units and frames are in the field names: ``_m`` metres, ``_rad``
radians, ``_px`` pixels, ``_ns`` nanoseconds since the Unix epoch (``time.time_ns``),
``_base`` the arm's base frame (X towards the head, Z up).

Wire-compatibility rules (for adapters in other languages, see ``docs/protocol.md``):
fields are only ever added with a default; a change that breaks a reader bumps
:data:`SCHEMA_VERSION`, and a receiver refuses any other version.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from msgspec import Meta, Struct

SCHEMA_VERSION = 1
"""Bumped on any change a reader of the previous version could misread."""

MAX_IMAGE_SIDE_PX = 8192
MAX_LIST = 4096

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Joints6 = tuple[float, float, float, float, float, float]
Pair = tuple[float, float]
Name = Annotated[str, Meta(min_length=1, max_length=128)]
Text = Annotated[str, Meta(max_length=4096)]
NonNeg = Annotated[int, Meta(ge=0)]


def vec3(v: object) -> Vec3:
    """A (3,) array or sequence as the wire's ``(x, y, z)`` tuple of floats."""
    x, y, z = (float(c) for c in v)  # type: ignore[attr-defined]
    return (x, y, z)


def _check_finite(obj: Struct) -> None:
    # msgspec accepts NaN and inf as floats; a control loop must never see them.
    for name in obj.__struct_fields__:
        value = getattr(obj, name)
        if isinstance(value, float):
            if not math.isfinite(value):
                raise ValueError(f"{name}: non-finite value {value!r}")
        elif isinstance(value, tuple | list) and value and isinstance(value[0], float | int):
            for i, v in enumerate(value):
                if isinstance(v, float) and not math.isfinite(v):
                    raise ValueError(f"{name}[{i}]: non-finite value {v!r}")


class Message(Struct, kw_only=True):
    """Base of every struct on the wire: rejects NaN and infinite numbers on decode."""

    def __post_init__(self) -> None:
        _check_finite(self)


class Stamp(Message, array_like=True):
    """One hop of a message's trace: which stage touched it, and when."""

    stage: Name
    stamp_ns: NonNeg


class Header(Message, kw_only=True):
    """Carried by every top-level message.

    ``stamp_ns`` is when the content was produced (for frames: the capture instant);
    ``trace`` grows by one :class:`Stamp` per stage on the way (capture, publish, receive,
    features, control, ...), so a servo cycle's latency splits by stage without a wire change.
    """

    schema_version: int = SCHEMA_VERSION
    sender: Name
    seq: NonNeg
    stamp_ns: NonNeg
    trace: Annotated[list[Stamp], Meta(max_length=64)] = []

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.schema_version != SCHEMA_VERSION:
            raise ValueError(
                f"schema_version: got {self.schema_version}, this build speaks {SCHEMA_VERSION};"
                " run the same vservo version on both ends"
            )


_DTYPES: dict[str, np.dtype] = {
    "uint8": np.dtype(np.uint8),
    "uint16": np.dtype(np.uint16),
    "float32": np.dtype(np.float32),
}


class Image(Message, kw_only=True):
    """A raw image: row-major, ``height x width x channels``, row 0 at the top."""

    width: Annotated[int, Meta(ge=1, le=MAX_IMAGE_SIDE_PX)]
    height: Annotated[int, Meta(ge=1, le=MAX_IMAGE_SIDE_PX)]
    channels: Annotated[int, Meta(ge=1, le=4)] = 1
    dtype: Literal["uint8", "uint16", "float32"] = "uint8"
    data: bytes

    def __post_init__(self) -> None:
        expected = self.width * self.height * self.channels * _DTYPES[self.dtype].itemsize
        if len(self.data) != expected:
            raise ValueError(
                f"data: {len(self.data)} bytes, expected {expected} for "
                f"{self.height}x{self.width}x{self.channels} {self.dtype}"
            )

    @classmethod
    def from_array(cls, array: np.ndarray) -> Image:
        """``array``: (H, W) or (H, W, C) of uint8, uint16 or float32."""
        if array.ndim not in (2, 3):
            raise ValueError(f"image array must be (H, W) or (H, W, C), got shape {array.shape}")
        if array.dtype.name not in _DTYPES:
            raise ValueError(f"image dtype {array.dtype} not one of {sorted(_DTYPES)}")
        h, w = array.shape[:2]
        c = 1 if array.ndim == 2 else array.shape[2]
        return cls(
            width=w,
            height=h,
            channels=c,
            dtype=array.dtype.name,  # type: ignore[arg-type]
            data=np.ascontiguousarray(array).tobytes(),
        )

    def to_array(self) -> np.ndarray:
        """(H, W) for one channel, else (H, W, C); a read-only view on ``data``."""
        a = np.frombuffer(self.data, dtype=_DTYPES[self.dtype])
        shape = (
            (self.height, self.width)
            if self.channels == 1
            else (self.height, self.width, self.channels)
        )
        return a.reshape(shape)
