"""The controller's jobs, one module each, and the one registry of them.

Every job is listed here, explicitly, with a one-line summary: importing a module never
registers anything. Add a job by writing ``jobs/<name>.py`` with a
``job_<name>(ctx, params) -> (path, summary)`` function and a :class:`JobSpec` line below.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from services.controller.jobs import (
    assemble,
    calibrate,
    calibrate_assembly,
    calibrate_overhead,
    grasp,
    grasp_all,
    grid,
    inspect,
    look_and_move,
    servo_spot,
    tour,
)
from services.controller.jobs.context import JobContext, JobFn, TipSample
from services.controller.jobs.params import Params
from vservo.errors import UnknownNameError

__all__ = ["JOBS", "JobContext", "JobFn", "JobSpec", "Params", "TipSample", "get_job"]


@dataclass(frozen=True)
class JobSpec:
    """A registered job: its request name, its function and what it does in one line."""

    name: str
    fn: JobFn
    summary: str


_SPECS = (
    JobSpec("tour", tour.job_tour, "visit the working space's 8 corners and its centre"),
    JobSpec("grid", grid.job_grid, "visit an nx x ny x nz grid of the working space"),
    JobSpec(
        "calibrate",
        calibrate.job_calibrate,
        "M1, M2 from samples, optical axes, fields of sharp view; to the calibration file",
    ),
    JobSpec(
        "calibrate_overhead",
        calibrate_overhead.job_calibrate_overhead,
        "the overhead camera's M and table homography from the gripper's marker",
    ),
    JobSpec(
        "grasp",
        grasp.job_grasp,
        "take one object seen by the overhead camera, check it is held, put it back",
    ),
    JobSpec(
        "grasp_all",
        grasp_all.job_grasp_all,
        "take every object on the table one after another, each put back",
    ),
    JobSpec(
        "inspect",
        inspect.job_inspect,
        "grasp an object, view its face, describe its shape, choose the hole it fits",
    ),
    JobSpec(
        "calibrate_assembly",
        calibrate_assembly.job_calibrate_assembly,
        "M1, M2 of the assembly view (the head on the board) from the hand tip over the board",
    ),
    JobSpec(
        "assemble",
        assemble.job_assemble,
        "grasp and inspect a cylinder, servo it over its hole with both cameras, put it back",
    ),
    JobSpec(
        "servo_spot",
        servo_spot.job_servo_spot,
        "servo the hand tip onto the light spot with the stacked Jacobian",
    ),
    JobSpec(
        "look_and_move",
        look_and_move.job_look_and_move,
        "triangulate the light spot and move there in one step",
    ),
)

JOBS: Mapping[str, JobSpec] = MappingProxyType({spec.name: spec for spec in _SPECS})
"""Job name -> :class:`JobSpec`, in the order above."""


def get_job(name: str) -> JobSpec:
    """The job called ``name``; :class:`UnknownNameError` lists the valid names."""
    try:
        return JOBS[name]
    except KeyError:
        raise UnknownNameError("job", name, list(JOBS)) from None
