"""The stereo head: its state and commands (pan, tilt, vergence, zoom, focus)."""

from __future__ import annotations

from protocol.messages.base import (
    Header,
    Message,
    NonNeg,
    Pair,
)


class HeadState(Message, kw_only=True):
    """The stereo head's pose and optics; index 0 is the left camera, 1 the right."""

    pan_rad: float
    tilt_rad: float
    vergence_rad: float
    focal_length_m: Pair
    focus_distance_m: Pair
    moving: bool = False


class HeadStateMsg(Message, kw_only=True):
    header: Header
    state: HeadState


class HeadCommand(Message, kw_only=True):
    """Absolute set-points; ``None`` keeps the current value of that axis."""

    header: Header
    command_id: NonNeg
    pan_rad: float | None = None
    tilt_rad: float | None = None
    vergence_rad: float | None = None
    focal_length_m: Pair | None = None
    focus_distance_m: Pair | None = None
    wait: bool = True
