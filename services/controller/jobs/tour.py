"""The ``tour`` job: the working space's 8 corners, then its centre, a tip sample at each."""

from __future__ import annotations

from services.controller.jobs.context import JobContext
from services.controller.jobs.params import Params
from services.controller.jobs.sampling import run_sample_job
from vservo import calib
from vservo.cell import WORKING_SPACE

__all__ = ["job_tour"]


def job_tour(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """The 8 corners of the working space, then its centre; no parameters."""
    return run_sample_job(ctx, calib.tour_places(WORKING_SPACE), "tour")
