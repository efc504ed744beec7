"""The overhead colour camera's measurements (Section 6): the calibration marker and the
objects on the table, each with its grasp line, from the features service."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from msgspec import Meta

from protocol.messages.base import Header, Message, NonNeg, Pair, Text, Vec3

OverheadKind = Literal["marker", "objects"]
OVERHEAD_KINDS: tuple[str, ...] = ("marker", "objects")
"""What an :class:`OverheadRequest` may ask for: the gripper's calibration marker, the
object regions (segmented on U and V) with their grasp lines."""


class OverheadRequest(Message, kw_only=True):
    """Measure on an overhead frame captured after ``not_before_ns``."""

    header: Header
    not_before_ns: NonNeg = 0
    kinds: Annotated[list[OverheadKind], Meta(min_length=1, max_length=2)] = msgspec.field(
        default_factory=lambda: ["objects"]
    )
    timeout_s: Annotated[float, Meta(gt=0, le=60)] = 3.0


class OverheadMarker(Message, kw_only=True):
    """The calibration marker: ``found`` with its centre, or the reason it was not."""

    found: bool
    x_px: float = 0.0
    y_px: float = 0.0
    area_px: float = 0.0
    roundness: float = 0.0
    reason: Text = ""


class OverheadRegion(Message, kw_only=True):
    """One object region of the overhead image and its grasp line (pixels: x right, y down)."""

    centre_px: Pair
    """Centre of gravity of the filled region."""
    area_px: Annotated[float, Meta(ge=0)]
    polygon_px: Annotated[list[Pair], Meta(max_length=256)]
    mean_yuv: Vec3
    """Mean Y, U, V of its pixels (U, V centred at 0): its colour."""
    touches_border: bool
    grasp_angle_rad: float
    """Direction of the jaws in the image (the longest polygon edge), (-pi/2, pi/2]."""
    grasp_width_px: Annotated[float, Meta(ge=0)]
    """Extent across the jaws: the opening they need."""
    round: bool
    """No longest edge (a cylinder end on): any jaw direction grasps."""
    grasp_reason: Text = ""
    """Empty, or why no grasp line could be drawn (then the angle is 0)."""


class OverheadFeatures(Message, kw_only=True):
    """The answer to :class:`OverheadRequest`; ``header.stamp_ns`` is the capture instant."""

    header: Header
    frame_seq: NonNeg
    capture_ns: NonNeg
    width_px: NonNeg
    height_px: NonNeg
    marker: OverheadMarker | None = None
    regions: Annotated[list[OverheadRegion], Meta(max_length=64)] = []
    """Largest first (only when asked for ``objects``)."""
    table_uv: Pair = (0.0, 0.0)
    """The table's chroma the regions were cut against."""
    message: Text = ""
    """Why the segmentation failed (no homogeneous table), else empty."""
