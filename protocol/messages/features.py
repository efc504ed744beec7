"""Image measurements: points found in each camera and the requests for them."""

from __future__ import annotations

from typing import Annotated

import msgspec
from msgspec import Meta

from protocol.messages.base import (
    Header,
    Message,
    Name,
    NonNeg,
    Text,
)
from protocol.messages.head import HeadState

FINGER_END_KINDS = ("finger_end_a", "finger_end_b")
"""Point kinds sent with every hand tip found: each finger's end centre (where its middle
line meets the fingers' end line), the fingers in image order (left to right for fingers
pointing down), for a stereo consumer's perspective correction of the hand tip."""


class PointFeature(Message, kw_only=True):
    """One point measured in one image (``camera`` 0 = left, 1 = right)."""

    kind: Name
    """e.g. "hand_tip", "light_spot"; later phases add their own kinds."""
    camera: Annotated[int, Meta(ge=0, le=7)]
    found: bool
    x_px: float = 0.0
    y_px: float = 0.0
    confidence: Annotated[float, Meta(ge=0, le=1)] = 0.0
    reason: Text = ""
    """Why not found, or how the point was obtained."""


class Features(Message, kw_only=True):
    header: Header
    frame_seq: NonNeg
    capture_ns: NonNeg
    points: Annotated[list[PointFeature], Meta(max_length=256)] = []
    scalars: dict[Name, float] = {}
    """Named scalar measurements (finger thickness, tilt, ...), for later phases."""

    def get(self, kind: str, camera: int) -> PointFeature | None:
        for p in self.points:
            if p.kind == kind and p.camera == camera:
                return p
        return None


class MeasureRequest(Message, kw_only=True):
    """Ask the features service to measure on a frame captured after ``not_before_ns``."""

    header: Header
    not_before_ns: NonNeg = 0
    kinds: Annotated[list[Name], Meta(max_length=32)] = msgspec.field(
        default_factory=lambda: ["hand_tip"]
    )
    timeout_s: Annotated[float, Meta(gt=0, le=60)] = 3.0


class AcquireTemplatesRequest(Message, kw_only=True):
    """Ask the features service to take each camera's finger-tip template from a frame
    captured after ``not_before_ns`` (the hand at rest, both finger tips in view: a set-up
    step, e.g. at the first calibration place)."""

    header: Header
    not_before_ns: NonNeg = 0
    timeout_s: Annotated[float, Meta(gt=0, le=60)] = 3.0


class AcquireTemplatesReply(Message, kw_only=True):
    """The answer to :class:`AcquireTemplatesRequest`. ``ok``: both cameras' templates were
    taken and are used from now on; otherwise neither changed and ``message`` says why (the
    detector's reason). ``header.stamp_ns`` is the capture instant of the frame used."""

    header: Header
    ok: bool
    message: Text
    confidence: Annotated[list[Annotated[float, Meta(ge=0, le=1)]], Meta(max_length=8)] = []
    """Per camera (0 left, 1 right), the hand-tip detection's confidence in that frame;
    empty when no frame was measured."""
    saved_path: Text = ""
    """Where the templates were saved (the service's ``--tip-templates``); empty: in memory
    only."""


class SpotReferenceRequest(Message, kw_only=True):
    """The light spot is OFF now: the features service takes the next frame of both
    cameras captured after ``not_before_ns`` as the spot-off reference, valid at that
    frame's head pose (the light spot is then what got brighter against it). ``clear``:
    forget the reference instead (no frame is taken)."""

    header: Header
    not_before_ns: NonNeg = 0
    clear: bool = False
    timeout_s: Annotated[float, Meta(gt=0, le=60)] = 3.0


class SpotReferenceReply(Message, kw_only=True):
    """The answer to :class:`SpotReferenceRequest`. ``ok``: the reference was set (or
    cleared); ``head`` is the pose it holds for (None when cleared, or when the frame had
    no head state). ``header.stamp_ns`` is the capture instant of the frame used."""

    header: Header
    ok: bool
    message: Text
    head: HeadState | None = None
