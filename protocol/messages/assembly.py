"""Assembly servoing (Section 8): the board's plate in both stereo images, the hole's and
the held cylinder's lower half-ellipses and their tangent points."""

from __future__ import annotations

from typing import Annotated, Literal

from msgspec import Meta

from protocol.messages.base import Header, Message, NonNeg, Pair, Text

AssemblyAction = Literal["plate", "hole", "peg"]
ASSEMBLY_ACTIONS: tuple[str, ...] = ("plate", "hole", "peg")
"""What an :class:`AssemblyRequest` asks, in both images of one fresh stereo frame:

* ``plate``: the plate's top face (its corners, edges and their vanishing point) -- before
  the peg comes near: the controller keeps it while the head and the board stay;
* ``hole``: the round hole at ``hole_centre_plate_m`` of ``hole_radius_m``: its lower
  half-ellipse and tangent point (the servo's Q*);
* ``peg``: the held cylinder's bottom face near ``peg_outline_px`` (the controller's
  prediction): its lower half-ellipse and tangent point (the servo's Q(t)); the hole's rim
  (``hole_seen``, or measured in this frame) is left out of the peg's search.
"""

TangentRuleName = Literal["vanishing", "parallel", "centre"]
MAX_OUTLINE = 256

Quad = Annotated[list[Pair], Meta(min_length=4, max_length=4)]
Outline = Annotated[list[Pair], Meta(min_length=5, max_length=MAX_OUTLINE)]


class PlateSeen(Message, kw_only=True):
    """The plate's top face in one image."""

    corners_px: Quad
    """Far left, far right, near right, near left."""
    vanishing_h: tuple[float, float, float]
    """Where its far and near edges meet (homogeneous, unit norm)."""


class HalfEllipseSeen(Message, kw_only=True):
    """A lower half-ellipse in one image and its tangent point."""

    tangent_px: Pair
    centre_px: Pair
    a_px: Annotated[float, Meta(gt=0)]
    b_px: Annotated[float, Meta(gt=0)]
    angle_rad: float
    coverage: Annotated[float, Meta(ge=0)]
    """Edge points found over the lower half's length in pixels."""
    rms_px: Annotated[float, Meta(ge=0)]


class AssemblyRequest(Message, kw_only=True):
    """One measurement on both images of a stereo frame captured after ``not_before_ns``."""

    header: Header
    action: AssemblyAction
    not_before_ns: NonNeg = 0
    plates: Annotated[list[PlateSeen], Meta(max_length=2)] = []
    """``hole``, ``peg``: the plate as ``plate`` found it, left then right."""
    hole_centre_plate_m: Pair = (0.0, 0.0)
    hole_radius_m: Annotated[float, Meta(ge=0.0, le=0.2)] = 0.0
    """``hole`` (and ``peg``, if > 0): the round hole chosen (Section 7)."""
    peg_outline_px: Annotated[list[Outline], Meta(max_length=2)] = []
    """``peg``: the bottom face's circle as the calibration projects it, left then right."""
    hole_seen: Annotated[list[HalfEllipseSeen], Meta(max_length=2)] = []
    """``peg``: the hole as a ``hole`` request measured it (the hand away), left then right:
    its rim is left out of the peg's search (the peg hides part of it now). Empty with
    ``hole_radius_m`` > 0: the hole is measured in this frame too."""
    rule: TangentRuleName = "vanishing"
    """Which point of each half-ellipse: the tangent point through the edges' vanishing
    point, the tangent point of the near edge translated keeping its image orientation
    (the paper's), or the ellipse's centre (a tilted peg's tangent point slides)."""
    record_dir: Text = ""
    """Where the features service also writes both images with what it found drawn."""
    timeout_s: Annotated[float, Meta(gt=0, le=60)] = 3.0


class AssemblyReply(Message, kw_only=True):
    """The answer to :class:`AssemblyRequest`. ``ok`` False: ``message`` says which image
    and why. ``capture_ns``: the frame's capture instant."""

    header: Header
    action: AssemblyAction
    ok: bool
    message: Text
    capture_ns: NonNeg = 0
    plates: Annotated[list[PlateSeen], Meta(max_length=2)] = []
    hole: Annotated[list[HalfEllipseSeen], Meta(max_length=2)] = []
    peg: Annotated[list[HalfEllipseSeen], Meta(max_length=2)] = []
    notes: Text = ""
