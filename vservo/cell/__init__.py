"""What every layer knows of the cell: the working space, the arm's box, the latency budgets."""

from vservo.cell.workspace import ARM_BOX, ARM_BOX_MARGIN_M, WORKING_SPACE, WorkingSpace

__all__ = ["ARM_BOX", "ARM_BOX_MARGIN_M", "WORKING_SPACE", "WorkingSpace"]
