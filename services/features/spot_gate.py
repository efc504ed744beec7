"""The light spot against a spot-off reference while the arm moves (issue 9).

The reference is taken with the spot off and the arm where it was then; the spot-on frames
that follow show the arm elsewhere as it servos, and the difference (spot-on minus
spot-off, saturating) keeps whatever got brighter: the spot, and the arm's lit parts where
it moved over a darker background. Measured on Table 3 row 5 (wide cameras, head panned
10 / tilted 5 deg, 11.25 mm): the spot itself stays within 0.05 px of its true projection
(measured in the lab), but the moved arm's blobs compete, the confidence falls from
0.6-0.7 to 0.28-0.5 and a blob of the arm could outscore the spot.

The reference holds only at its head pose, where the spot (a fixed point) has one image
place. So the first spot found against a reference is its anchor, per camera: the frame
right after the reference, the scene the same but the spot, is the clean one. Later, a
spot found against the same reference farther than :data:`GATE_RADIUS_PX` from the anchor
is something that moved since, not the spot: reported not found, with the reason (a
servo then keeps its last goal). Nothing changes without a reference or at another pose.
"""

from __future__ import annotations

import math
import threading

from protocol.messages import HeadState
from services.features.cameras import _same_pose
from services.features.types import PointResult

__all__ = ["GATE_RADIUS_PX", "SpotGate"]

GATE_RADIUS_PX = 10.0
"""How far (full-resolution px) a spot found against the reference may lie from the anchor:
a spot partly hidden by the fingers moves its centroid by its radius at most (3-4 px)."""


class SpotGate:
    """Per camera, the anchor of the current spot-off reference (thread-safe)."""

    def __init__(self, radius_px: float = GATE_RADIUS_PX) -> None:
        self.radius_px = radius_px
        self._lock = threading.Lock()
        self._active = False
        self._head: HeadState | None = None
        self._anchor: dict[int, tuple[float, float]] = {}

    def reset(self, head: HeadState | None) -> None:
        """A new reference, taken at head pose ``head``: no anchor yet."""
        with self._lock:
            self._active, self._head = True, head
            self._anchor.clear()

    def clear(self) -> None:
        """The reference was forgotten: nothing is gated."""
        with self._lock:
            self._active, self._head = False, None
            self._anchor.clear()

    def check(self, cam: int, head: HeadState | None, r: PointResult) -> PointResult:
        """``r``, camera ``cam``'s light spot in a frame at ``head``; not found when it
        was measured against the reference and lies off that reference's anchor."""
        if not r.found:
            return r
        with self._lock:
            if not self._active or not _same_pose(self._head, head):
                return r
            anchor = self._anchor.setdefault(cam, (r.x_px, r.y_px))
        off_px = math.hypot(r.x_px - anchor[0], r.y_px - anchor[1])
        if off_px <= self.radius_px:
            return r
        return PointResult(
            False, r.x_px, r.y_px, r.confidence,
            f"light spot off its place: {r.reason}, {off_px:.0f} px from where the spot was "
            f"found against this spot-off reference (more than {self.radius_px:g} px): "
            "something that moved since the reference (the arm), not the spot; take a new "
            "reference (spot off, then on) if the spot was moved",
        )  # fmt: skip
