"""The ``grid`` job: an ``nx x ny x nz`` grid of equidistant places (Section 4's stops)."""

from __future__ import annotations

from services.controller.jobs.context import JobContext
from services.controller.jobs.params import Params, grid_param
from services.controller.jobs.sampling import run_sample_job
from vservo import calib
from vservo.cell import WORKING_SPACE

__all__ = ["GRID_DEFAULT", "job_grid"]

GRID_DEFAULT = (3, 5, 3)
"""45 places, the calibration's default set."""


def job_grid(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """An ``nx x ny x nz`` grid over the working space (defaults 3 x 5 x 3 = 45)."""
    n = grid_param(params, GRID_DEFAULT, calib.GRID_MAX)
    return run_sample_job(ctx, calib.grid_places(WORKING_SPACE, *n), "grid")
