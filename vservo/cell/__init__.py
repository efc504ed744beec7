"""What every layer knows of the cell: the working space, the arm's box, the objects area and
the gripper's calibration marker, the latency budgets."""

from vservo.cell.handling import (
    FINGERS_DOWN_QUAT,
    GRASP,
    HANDLING_BOX,
    MARKER,
    OBJECTS_AREA,
    GraspSpec,
    Marker,
    ObjectsArea,
)
from vservo.cell.workspace import ARM_BOX, ARM_BOX_MARGIN_M, WORKING_SPACE, WorkingSpace

__all__ = [
    "ARM_BOX",
    "ARM_BOX_MARGIN_M",
    "FINGERS_DOWN_QUAT",
    "GRASP",
    "HANDLING_BOX",
    "MARKER",
    "OBJECTS_AREA",
    "WORKING_SPACE",
    "GraspSpec",
    "Marker",
    "ObjectsArea",
    "WorkingSpace",
]
