"""Camera frames: the stereo pair, the overhead colour camera, capture requests."""

from __future__ import annotations

from typing import Annotated

from msgspec import Meta

from protocol.messages.base import (
    Header,
    Image,
    Message,
    NonNeg,
)
from protocol.messages.head import HeadState


class StereoFrame(Message, kw_only=True):
    """Left and right monochrome images taken at the same instant ``header.stamp_ns``."""

    header: Header
    frame_seq: NonNeg
    left: Image
    right: Image
    head: HeadState | None = None


class ColourFrame(Message, kw_only=True):
    header: Header
    frame_seq: NonNeg
    image: Image


class CaptureRequest(Message, kw_only=True):
    """Ask for a frame captured no earlier than ``not_before_ns`` (e.g. a motion's end)."""

    header: Header
    not_before_ns: NonNeg = 0
    timeout_s: Annotated[float, Meta(gt=0, le=60)] = 2.0
    publish: bool = True
