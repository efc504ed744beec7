"""The calibration model: the versioned file of M1, M2, optical axes and sharp-view fields,
the calibration's stopping places and the field-of-sharp-view maths."""

from vservo.calib.model import (
    DEFAULT_PATH,
    FORMAT,
    HOW_TO,
    VERSION,
    AxisEstimate,
    Calibration,
    CameraCalibration,
    SharpView,
    load,
)
from vservo.calib.places import (
    GRID_MAX,
    SAMPLE_GRIDS,
    corner_places,
    grid_places,
    sample_places,
    tour_places,
)
from vservo.calib.sharp_view import (
    MIN_MEASUREMENTS,
    SharpLimits,
    field_of_sharp_view,
    image_corners_px,
    scan_places,
    sharp_limits,
    sharp_view_rectangle,
)

__all__ = [
    "DEFAULT_PATH",
    "FORMAT",
    "GRID_MAX",
    "HOW_TO",
    "MIN_MEASUREMENTS",
    "SAMPLE_GRIDS",
    "VERSION",
    "AxisEstimate",
    "Calibration",
    "CameraCalibration",
    "SharpLimits",
    "SharpView",
    "corner_places",
    "field_of_sharp_view",
    "grid_places",
    "image_corners_px",
    "load",
    "sample_places",
    "scan_places",
    "sharp_limits",
    "sharp_view_rectangle",
    "tour_places",
]
