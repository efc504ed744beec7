"""Shape inspection (Section 7): the standardised view of the held object against its
background, the finger patterns of a viewing set-up, and the board's holes."""

from __future__ import annotations

from typing import Annotated, Literal

from msgspec import Meta

from protocol.messages.base import Header, Message, NonNeg, Pair, Text

InspectAction = Literal["pattern_view", "pattern_background", "view", "background", "board"]
INSPECT_ACTIONS: tuple[str, ...] = (
    "pattern_view", "pattern_background", "view", "background", "board",
)  # fmt: skip
"""What an :class:`InspectRequest` asks, in the order a job uses them:

* ``pattern_view`` / ``pattern_background``: the EMPTY hand at the standard view, then the
  same view with the hand moved out of it: the finger pattern of this viewing set-up,
  saved to ``setup_path``;
* ``view`` / ``background``: the same with the object held: the object's region (the
  difference of both, the fingers suppressed by the pattern) and its shape descriptor;
* ``board``: the board's holes in a frame of the board view, each described the same way.
"""

MAX_CONTOUR = 1024
MAX_DESCRIPTOR = 16


class InspectRequest(Message, kw_only=True):
    """One step of the inspection on camera ``camera``'s image of a frame captured after
    ``not_before_ns``."""

    header: Header
    action: InspectAction
    not_before_ns: NonNeg = 0
    camera: Annotated[int, Meta(ge=0, le=1)] = 0
    setup_path: Text = ""
    """The finger pattern's file: written by ``pattern_background``, read by ``background``."""
    opening_m: Annotated[float, Meta(ge=0.0, le=0.5)] = 0.0
    """The gripper's opening now (the arm's report), stored with a pattern."""
    record_dir: Text = ""
    """Where the features service also writes the step's images (PNG: the frame, the
    difference, the suppressed fingers, the region; the board and its rectified view) for a
    viewer or a report; empty: nowhere."""
    timeout_s: Annotated[float, Meta(gt=0, le=60)] = 3.0


class Fingers(Message, kw_only=True):
    """The fingers in the image (the hand-tip detector's lines): the standardised view's
    measurements."""

    tip_px: Pair
    direction_rad: float
    """Hand axis towards the tip, atan2(dy, dx) (pi / 2: pointing straight down)."""
    finger_width_px: Annotated[float, Meta(ge=0)]
    gap_px: Annotated[float, Meta(ge=0)]
    confidence: Annotated[float, Meta(ge=0, le=1)]


class ShapeRegion(Message, kw_only=True):
    """An extracted region and its autoregressive boundary descriptor."""

    centre_px: Pair
    area_px: Annotated[float, Meta(ge=0)]
    equivalent_diameter_px: Annotated[float, Meta(ge=0)]
    contour_px: Annotated[list[Pair], Meta(max_length=MAX_CONTOUR)]
    """Outline (subsampled to at most MAX_CONTOUR points), in the image it was found in."""
    features: Annotated[list[float], Meta(min_length=1, max_length=MAX_DESCRIPTOR)]
    """The AR descriptor (vservo.vision.ar_shape): invariant to translation, rotation, start."""
    mean_radius_px: Annotated[float, Meta(ge=0)]
    extent_px: Pair = (0.0, 0.0)
    """The sides of its minimum-area rectangle, the longer first: what must fit."""


class BoardHole(Message, kw_only=True):
    """One hole of the board, measured in the rectified (metric) view of the plate."""

    index: NonNeg
    centre_plate_m: Pair
    """In the plate's frame (origin at its centre, axes along its edges)."""
    centre_px: Pair
    """In the camera image the board was seen in."""
    mean_radius_m: Annotated[float, Meta(ge=0)]
    area_m2: Annotated[float, Meta(ge=0)]
    region: ShapeRegion
    """In the rectified view (``m_per_px`` of the reply)."""


class InspectReply(Message, kw_only=True):
    """The answer to :class:`InspectRequest`. ``ok`` False: ``message`` says why and nothing
    was stored. ``header.stamp_ns`` is the capture instant of the frame used."""

    header: Header
    action: InspectAction
    ok: bool
    message: Text
    capture_ns: NonNeg = 0
    fingers: Fingers | None = None
    """``pattern_*``, ``view``: the fingers found in the frame."""
    region: ShapeRegion | None = None
    """``background``: the object's region."""
    holes: Annotated[list[BoardHole], Meta(max_length=64)] = []
    """``board``: every hole found, left to right in the image."""
    m_per_px: Annotated[float, Meta(ge=0)] = 0.0
    """``board``: scale of the rectified view."""
    notes: Text = ""
