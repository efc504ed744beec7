"""The board fixture as the cell knows it: its plate's drawing and the head's view of it.

A real cell knows its fixtures from their drawings: the board's plate is 180 x 300 mm, so
its top face, once found in an image, fixes the homography onto a metric top view without
any camera calibration (the head's calibration does not hold once it has panned, tilted
and zoomed for the board). What is *measured* is the holes: their shapes, sizes and places
on the plate (``vservo.vision.board``).
"""

from __future__ import annotations

from dataclasses import dataclass

from vservo.cell.workspace import WorkingSpace

__all__ = ["ASSEMBLY_BOX", "ASSEMBLY_SPACE", "BOARD_PLATE_SIZE_M", "BOARD_VIEW", "BoardView"]

BOARD_PLATE_SIZE_M: tuple[float, float] = (0.18, 0.30)
"""(x, y) edge lengths of the plate's top face: x the short edges (towards the stereo
head, image down), y the long edges (image right)."""


@dataclass(frozen=True)
class BoardView:
    """A head pose for looking at the board, relative to the nominal pose (pan 0, tilt
    15 deg, vergence on the working-space centre; vergence is kept)."""

    pan_offset_rad: float
    """Added to the nominal pan."""
    tilt_offset_rad: float
    """Added to the nominal tilt (> 0 looks further down)."""
    focal_length_m: float
    """Both stereo cameras' zoom."""
    focus_distance_m: float
    """Both cameras' focus (object distance along the optical axis)."""


BOARD_VIEW = BoardView(
    pan_offset_rad=0.0,
    tilt_offset_rad=0.159,
    focal_length_m=0.030,
    focus_distance_m=1.48,
)
"""The plate as large as the head allows in the left image: the longest focal length
(30 mm, the zoom's limit) and the left camera's axis tilted 9.1 deg further down, onto
the plate's centre. The plate (top and front faces) then spans ~465 x 136 px of the
640 x 480 image with ~87 px to spare left and right and ~170 px above and below (the
view angle is fixed by the head's place: the camera looks down on the plate at ~24 deg,
so the plate's 180 mm appear ~0.6 px/mm and its 300 mm ~1.55 px/mm). Focus at the plate
centre's depth along the axis (1.484 m). Pan stays nominal: the plate centre is under the
working-space centre, on which the left axis already verges."""


ASSEMBLY_SPACE = WorkingSpace(centre_base_m=(0.55, 0.0, 0.305), size_m=(0.14, 0.24, 0.07))
"""Where the assembly view is calibrated (Section 8, the hand tip with the fingers down,
as Section 4's working space): over the plate (its top face at z = 0.22 m, centred under
the working space), the finger tips 50-120 mm above it -- just above where the held pegs'
bottom faces are while the servo runs (the DLT's model is linear: a few centimetres below
its samples it holds). Lower, the fingers are seen against the holes and the detector
takes the holes for fingers (measured: 2 of 8 places at 30 mm). Seen by both cameras at
the board view (image rows 0-200 of 480, measured on the cell's true cameras)."""

ASSEMBLY_BOX = WorkingSpace(centre_base_m=(0.55, 0.0, 0.3225), size_m=(0.30, 0.44, 0.155))
"""Where the arm driver also accepts targets for the assembly: the hand tip 25-170 mm above
the plate over it and the +-50 mm the board may stand off its place (beside the working
space's box, which ends 70 mm above the plate)."""
