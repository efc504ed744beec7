"""The calibration model: the versioned file of M1, M2, optical axes and sharp-view fields."""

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

__all__ = [
    "DEFAULT_PATH",
    "FORMAT",
    "HOW_TO",
    "VERSION",
    "AxisEstimate",
    "Calibration",
    "CameraCalibration",
    "SharpView",
    "load",
]
