"""Result type shared by the detectors."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PointResult:
    """A point found (or honestly not found) in one image, pixel coordinates with (0, 0)
    at the centre of the top-left pixel."""

    found: bool
    x_px: float = 0.0
    y_px: float = 0.0
    confidence: float = 0.0
    reason: str = ""
    sharpness: float = 0.0
    """Edge sharpness of the finger boundaries: the steepest grey-level step across a
    boundary over the boundary's contrast, averaged (1 for a step edge, about
    1 / (2.5 sigma) for a Gaussian blur of sigma px); 0 where not measured."""
    direction_rad: float = 0.0
    """Hand tip: direction of the hand axis towards the tip, atan2(dy, dx) in the image
    (pi / 2 = fingers pointing down)."""
    finger_width_px: float = 0.0
    """Hand tip: apparent finger width at the tip, px; 0 where not measured."""
    gap_px: float = 0.0
    """Hand tip: gap between the fingers' inner boundaries at the tip, px."""
    finger_length_px: float = 0.0
    """Hand tip: visible finger length, px."""
    fit_rms_px: float = 0.0
    """Hand tip: RMS residual of the boundary points about their fitted lines, px."""
    finger_ends_px: tuple[float, ...] = ()
    """Hand tip: (xa, ya, xb, yb), each finger's end centre (its middle line meets the end
    line) in the image, the fingers in the order of the pair's ``e`` axis (left to right
    for fingers pointing down); empty where an outer side is not measured. The hand tip is
    their image midpoint, which is not the image of their 3D midpoint when the fingers are
    at different depths: a stereo consumer corrects for it
    (:func:`vservo.vs.perspective.midpoint_correction_px`)."""
