"""Errors of the image analysis; all derive from :class:`vservo.errors.VservoError`.

Each says what went wrong with the image or the mask and how to get past it.
"""

from __future__ import annotations

from vservo.errors import VservoError

__all__ = ["NoMatchError", "SegmentationError", "ShapeError", "VisionError"]


class VisionError(VservoError, ValueError):
    """An image or mask cannot be analysed as asked (wrong shape or dtype, nothing in it)."""


class SegmentationError(VisionError):
    """The overhead image has no homogeneous table to segment against (the dominant colour
    covers too little of the image), or is not an (H, W, 3) uint8 colour image."""


class ShapeError(VisionError):
    """A boundary is too small or degenerate to describe (fewer pixels than the descriptor's
    samples, zero area, a contour that folds back on itself)."""


class NoMatchError(VisionError):
    """The nearest hole is not clearly nearer than the second nearest: refused, not guessed.

    ``nearest`` and ``runner_up`` name the two candidates, ``margin`` is the second-nearest
    minus the nearest distance, ``min_margin`` what was asked.
    """

    def __init__(
        self, nearest: str, runner_up: str, margin: float, min_margin: float, detail: str = ""
    ) -> None:
        self.nearest = nearest
        self.runner_up = runner_up
        self.margin = float(margin)
        self.min_margin = float(min_margin)
        msg = (
            f"no hole matches clearly: {nearest!r} is nearest but {runner_up!r} is only "
            f"{margin:.4g} farther (a match needs a margin of at least {min_margin:.4g}); "
            "look at the peg again (a larger, sharper view), or lower min_margin knowingly"
        )
        super().__init__(msg + (f" ({detail})" if detail else ""))
