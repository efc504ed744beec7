"""Settings of the hand-tip detector (Section 4), with the reasons for their defaults."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HandTipParams:
    """Every threshold here is relative to the image (or a size prior), none is a grey level
    that a light level of 50 % .. 150 % would invalidate, except the noise floor
    ``min_contrast``."""

    expected_width_px: float = 9.0
    """Finger width first searched for (10 mm at 1.4 m through the 17 mm lens); the detector
    then follows the last width it measured. Only picks the search scale, not a limit."""
    min_width_px: float = 3.0
    max_width_px: float = 80.0
    min_area_px: int = 40
    """Smallest dark region (full-resolution pixels) kept as a finger candidate."""
    min_elongation: float = 2.5
    """Finger length over width, at least ..."""
    min_cut_elongation: float = 0.6
    """... or this for a region whose end the image border cuts (a finger entering the
    image: the tip may be only a finger width inside), if it is as black as the fingers
    (``black_darkness``)."""
    min_contrast: float = 12.0
    """Grey levels: a finger is darker than its surroundings by at least this (noise floor)."""
    core_fraction: float = 0.6
    """A candidate's core: the pixels at least this fraction as dark (relative darkness
    1 - grey / local background) as the candidate's own darkest decile."""
    min_darkness: float = 0.25
    """Relative darkness a pixel needs to be part of a candidate at all."""
    max_angle_deg: float = 12.0
    """The two fingers are parallel to within this."""
    max_darkness_ratio: float = 1.5
    """The two fingers' relative darkness (their darkest decile) differ by this factor at most."""
    max_length_ratio: float = 1.6
    max_width_ratio: float = 1.6
    min_gap_widths: float = 0.5
    max_gap_widths: float = 10.0
    max_level_lengths: float = 0.3
    """Finger ends offset along the axis by at most this fraction of the finger length."""
    black_darkness: float = 0.9
    """Relative darkness (of a region's darkest decile) that only the black fingers reach:
    0.95-0.97 in the cell, its board's holes 0.84, other dark things less. What the border
    leaves of a finger is trusted only that dark: a region shorter than ``min_elongation``
    cut by the border is a candidate, and a lone region at the border makes a "not found"
    name that border (the other finger beyond it), only then (a sliver of a finger the
    border runs along, narrower than a finger and at least 3.5 widths long: 0.65 of it, as
    its pixels are partly background)."""
    max_pairs: int = 3
    """Candidate pairs measured, best first, before giving up."""
    palm_margin: float = 0.12
    """The palm end must show a step across the gap this much (relative to the finger
    contrast) larger than the tip end; otherwise the direction prior decides."""

    canny_rel_high: float = 0.35
    """Canny's high threshold as a fraction of the ROI's 99.5 % gradient magnitude (the
    finger boundaries are the ROI's strongest edges); the low threshold is 0.4 x that."""
    hough_half_angle_deg: float = 8.0
    """Hough search around the candidate's direction."""
    hough_angle_step_deg: float = 0.25
    hough_offset_step_px: float = 0.5
    hough_min_votes: float = 0.35
    """A boundary line needs votes from at least this fraction of its expected length."""
    profile_half_px: int = 0
    """Half-length of a profile across a boundary; 0 = from the finger width."""
    straight_margin: float = 0.1
    """Side lines are measured away from the palm and the tip by this fraction of the
    finger length (and at least half a finger width + 1 px from the tip, where the end's
    blur reaches the side profiles)."""

    ncc_search_px: int = 4
    ncc_adjust_px: float = 3.0
    """Beyond this disagreement the NCC peak replaces the line-based estimate ..."""
    ncc_min_adjust_score: float = 0.8
    """... if its score is at least this; otherwise the detection is rejected."""
    min_confidence: float = 0.3
    fit_scale_px: float = 0.5
    """Boundary fit RMS at which the fit factor of the confidence is exp(-1)."""
    template_gap_tolerance: float = 0.35
    """An acquired template is used while (gap + width) / width is within this fraction of
    its own (an oblique view widens the fingers by up to ~25 %; a closed or wider opened
    gripper changes it more)."""
    min_acquire_confidence: float = 0.6

    finger_width_mm: float = 10.0
    end_face_depth_mm: float = 0.0
    """Thickness of the fingers' flat end face along the direction towards the cameras
    (tool x); 0 for knife edges. The image shows the face's edge nearest the camera as the
    outline's end (the face itself looks away); the hand tip is the face's middle, so the
    tip is moved up the hand axis by ``end_face_depth_mm / 2 * sin(view_elevation_deg)``,
    in pixels from the measured finger width (``finger_width_mm``). The simulator's
    realistic fingers have 3 mm."""
    view_elevation_deg: float = 15.0
    """Angle of the viewing rays to the plane normal to the fingers: the head's elevation
    above the working space in the paper's set-up (15 deg; 11-19 deg over the working
    space, which leaves +-0.1 px of the 3 mm face's 0.35 px correction)."""
