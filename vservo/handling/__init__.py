"""Handling (Sections 6-7): from what the overhead camera sees to how the hand takes it,
and how a grasp is checked without ground truth. Pure maths over the measurements and the
calibrations; the controller's jobs drive the arm with it."""

from vservo.handling.grasp_check import LiftCheck, check_lifted, check_width
from vservo.handling.grasp_plan import GraspPlan, SeenRegion, grasp_candidates

__all__ = ["GraspPlan", "LiftCheck", "SeenRegion", "check_lifted", "check_width",
           "grasp_candidates"]  # fmt: skip
