"""What every layer knows of the cell: the working space, the arm's box, the objects area and
the gripper's calibration marker, the latency budgets."""

from vservo.cell.board import ASSEMBLY_BOX as ASSEMBLY_BOX
from vservo.cell.board import ASSEMBLY_SPACE as ASSEMBLY_SPACE
from vservo.cell.board import BOARD_PLATE_SIZE_M as BOARD_PLATE_SIZE_M
from vservo.cell.board import BOARD_VIEW as BOARD_VIEW
from vservo.cell.handling import (
    FINGERS_DOWN_QUAT,
    GRASP,
    HANDLING_BOX,
    INSPECTION,
    MARKER,
    OBJECTS_AREA,
    GraspSpec,
    InspectionSpec,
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
    "INSPECTION",
    "MARKER",
    "OBJECTS_AREA",
    "WORKING_SPACE",
    "GraspSpec",
    "InspectionSpec",
    "Marker",
    "ObjectsArea",
    "WorkingSpace",
]
