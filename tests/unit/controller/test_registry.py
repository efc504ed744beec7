"""The job registry: every job listed explicitly, one line each; unknown names refused."""

from __future__ import annotations

import ast
import os

import pytest

import services.controller.jobs as jobs
from services.controller.jobs import JOBS, JobSpec, get_job
from vservo.errors import UnknownNameError

EXPECTED = ("tour", "grid", "calibrate", "calibrate_overhead", "grasp", "grasp_all", "inspect",
            "calibrate_assembly", "assemble", "servo_spot", "look_and_move")


def test_every_job_is_registered_once_with_a_summary() -> None:
    assert tuple(JOBS) == EXPECTED
    for name, spec in JOBS.items():
        assert isinstance(spec, JobSpec) and spec.name == name
        assert spec.summary and "\n" not in spec.summary and len(spec.summary) <= 90
        # One file per job, named after it.
        assert spec.fn.__module__ == f"services.controller.jobs.{name}"
        assert spec.fn.__name__ == f"job_{name}"
        assert get_job(name) is spec


def test_the_registry_cannot_be_changed_from_outside() -> None:
    with pytest.raises(TypeError):
        JOBS["dance"] = JOBS["tour"]  # type: ignore[index]


def test_an_unknown_job_lists_the_valid_names() -> None:
    with pytest.raises(UnknownNameError) as exc:
        get_job("dance")
    assert str(exc.value) == (
        "unknown job 'dance'; valid names: assemble, calibrate, calibrate_assembly, "
        "calibrate_overhead, grasp, grasp_all, grid, inspect, look_and_move, servo_spot, tour"
    )


def test_no_job_module_registers_itself() -> None:
    # Registration by side effect (``JOBS[...] = ...`` in a job module) is what this replaced.
    d = os.path.dirname(jobs.__file__)
    for f in sorted(os.listdir(d)):
        if not f.endswith(".py") or f == "__init__.py":
            continue
        with open(os.path.join(d, f)) as fh:
            tree = ast.parse(fh.read())
        names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        assert "JOBS" not in names, f"{f} refers to the registry"
