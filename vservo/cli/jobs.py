"""``vservo run`` and ``vservo calibrate``: controller jobs on a running cell."""

from __future__ import annotations

import os
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from protocol.bus import RemoteError, RequestTimeout
from protocol.messages import JobReply
from vservo.cli.common import CellOpt, Connect, ParamValue, Runs, _bus, _parse_params, console
from vservo.cli.progress import run_job
from vservo.runtime.rundir import make_run_dir

__all__ = ["calibrate", "run"]


def _job_on_cell(
    connect: str, cell: str, job: str, params: dict[str, ParamValue], run_dir: str,
    total: int | None,
) -> JobReply:
    """The job's reply, drawn with a progress bar; exit 2 if the cell refuses or never answers."""
    with _bus(connect, cell) as bus:
        try:
            return run_job(bus, job, params, run_dir, total)
        except (RemoteError, RequestTimeout) as exc:
            console.print(f"[red]{exc}[/]")
            raise typer.Exit(2) from None


def _job_names() -> str:
    from services.controller.jobs import JOBS

    return ", ".join(JOBS)


def run(
    job: Annotated[str, typer.Argument(help=f"job name: {_job_names()}")],
    param: Annotated[list[str] | None, typer.Option("--param", "-p", help="KEY=VALUE")] = None,
    connect: Connect = "tcp/127.0.0.1:7447",
    cell: CellOpt = "sim",
    runs: Runs = "runs",
) -> None:
    """Run a controller job on a running cell (the jobs, one line each: the controller's
    registry, ``services/controller/jobs/__init__.py``)."""
    params = _parse_params(param or [])
    run_dir = make_run_dir(runs, job)
    reply = _job_on_cell(connect, cell, job, params, run_dir, None)
    if not reply.ok:
        console.print(f"[red]job {job} failed:[/] {reply.message}")
        raise typer.Exit(1)
    console.print(f"job {job} done: {reply.summary}; results in {reply.result_path}")


def _calibrate_params(samples: int, grid: str) -> tuple[dict[str, ParamValue], int]:
    """The job's place parameters from ``--samples`` or ``--grid``, and how many places."""
    if grid:
        try:
            nx, ny, nz = (int(v) for v in grid.split(","))
        except ValueError:
            raise typer.BadParameter(f"--grid must be NX,NY,NZ, got {grid!r}") from None
        return {"nx": nx, "ny": ny, "nz": nz}, nx * ny * nz
    if samples not in (8, 45, 225):
        raise typer.BadParameter(f"--samples must be 8, 45 or 225, got {samples}")
    return {"samples": samples}, samples


def calibrate(
    samples: Annotated[int, typer.Option(help="8 (corners), 45 or 225 stopping places")] = 45,
    grid: Annotated[str, typer.Option(help="instead of --samples: NX,NY,NZ")] = "",
    output: Annotated[str, typer.Option(help="calibration file (default: the controller's)")] = "",
    sharp_view: Annotated[bool, typer.Option(help="also measure the field of sharp view")] = True,
    connect: Connect = "tcp/127.0.0.1:7447",
    cell: CellOpt = "sim",
    runs: Runs = "runs",
) -> None:
    """Calibrate by servoing (Sections 4-5): M1, M2, optical axes, fields of sharp view."""
    params: dict[str, ParamValue] = {"sharp_view": sharp_view}
    places, total = _calibrate_params(samples, grid)
    params.update(places)
    if output:
        params["output"] = os.path.abspath(output)
    run_dir = make_run_dir(runs, "calibrate")
    reply = _job_on_cell(connect, cell, "calibrate", params, run_dir, total)
    if not reply.ok:
        console.print(f"[red]calibration failed:[/] {reply.message}")
        raise typer.Exit(1)
    _print_calibration(str(reply.summary["path"]))
    console.print(f"{reply.summary['samples']} places in {reply.summary['elapsed_s']} s;"
                  f" saved {reply.summary['path']}; run dir {run_dir}")


def _print_calibration(path: str) -> None:
    """One row a camera: residuals, rejected samples, optical axis, field of sharp view."""
    from vservo import calib

    cal = calib.load(path)
    t = Table(title=f"calibration {path}")
    for col in ("camera", "samples used", "RMS px", "max px", "rejected", "axis point (m)",
                "axis direction", "sharp view (mm along the axis)"):
        t.add_column(col)
    for c in cal.cameras:
        ax = c.axis
        sv = c.sharp_view
        t.add_row(c.name, str(c.n_used), f"{c.rms_px:.3f}", f"{c.max_px:.3f}",
                  str(len(c.rejected)),
                  "-" if ax is None else str([round(v, 4) for v in ax.point_base_m]),
                  "-" if ax is None else str([round(v, 4) for v in ax.direction_base]),
                  "-" if sv is None else (
                      f"{'' if sv.near_bounded else '<'}{sv.near_offset_m * 1e3:.0f} .."
                      f" {'' if sv.far_bounded else '>'}{sv.far_offset_m * 1e3:.0f}"))
    Console().print(t)
