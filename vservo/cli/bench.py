"""``vservo bench``: benchmarks, commands that print medians and ratios measured in one run
(not tests).

``latency`` runs :func:`vservo.lab.bench.latency.run_latency`, ``load`` runs
:func:`vservo.lab.bench.load.run_load` or :func:`~vservo.lab.bench.load.run_sweep`; this
module turns their options into arguments, draws their progress and prints their tables
(:mod:`vservo.cli.bench_tables`). The lab is imported when a command runs, so that
``vservo --help`` stays fast.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console

from vservo.cli.common import console
from vservo.errors import CalibrationError, ConfigError

if TYPE_CHECKING:
    from rich.status import Status

__all__ = ["bench_app", "latency", "load"]

bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks: latency budgets, load, soak.")

load_console = Console(stderr=True, width=None if sys.stderr.isatty() else 150)
"""Wide tables also when the output goes to a file (rich would wrap them at 80 columns)."""


class StatusLine:
    """A spinner line on ``console`` driven by a run's callbacks: text shows or updates it,
    ``None`` takes it away (again: no effect)."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self._status: Status | None = None

    def status(self, text: str | None) -> None:
        if text is None:
            if self._status is not None:
                self._status.stop()
                self._status = None
        elif self._status is None:
            self._status = self.console.status(text)
            self._status.start()
        else:
            self._status.update(text)

    __call__ = status

    def failed(self, label: str, error: str) -> None:
        self.console.print(f"[red]{label} failed:[/] {error}")

    def config_done(self, label: str, result: dict[str, Any]) -> None:
        self.console.print(f"{label} {result['verdict']['why']} ({result['wall_s']:.0f} s)")


@bench_app.command("latency")
def latency(
    cycles: Annotated[int, typer.Option(help="servo cycles to measure")] = 60,
    profile: Annotated[str, typer.Option(help="budget profile: paper or video")] = "paper",
    connect: Annotated[str, typer.Option(help="a running cell instead of starting one")] = "",
    cell: str = "sim",
    fps: Annotated[float, typer.Option(help="stereo stream rate of the started cell")] = 10.0,
    seed: int = 0,
    runs: str = "runs",
) -> None:
    """Measure the servo cycle stage by stage and check it against a budget profile."""
    from vservo.cell.latency import get_budget
    from vservo.cli.bench_tables import print_rows
    from vservo.lab.bench import latency as bench_latency

    try:
        bench_latency.validate(cycles)
    except ConfigError as exc:
        raise typer.BadParameter(str(exc)) from None
    budget = get_budget(profile)

    def on_task(task: int, outcome: str, collected: int) -> None:
        console.print(f"task {task}: {outcome}; {collected} cycles")

    status = StatusLine(console)
    try:
        res = bench_latency.run_latency(
            budget, cycles, connect=connect, cell=cell, seed=seed, runs=runs,
            on_status=status, on_task=on_task,
        )
    except CalibrationError as exc:
        raise typer.BadParameter(str(exc)) from None
    finally:
        status(None)
    print_rows(res.rows, res.title)
    console.print(f"results: {res.run_dir}/latency.json, latency.png, latency.rrd")
    if res.over:
        console.print(f"[red]over budget:[/] {', '.join(res.over)}")
    raise typer.Exit(1 if res.over else 0)


@bench_app.command("load")
def load(
    cells: Annotated[int, typer.Option(help="independent cells on the one router")] = 1,
    viewers: Annotated[int, typer.Option(help="extra subscribers per stereo stream")] = 2,
    fps: Annotated[float, typer.Option(help="stereo frames per second")] = 10.0,
    duration_s: Annotated[
        float | None, typer.Option(help="load time per configuration [60; soak 600; sweep 45]")
    ] = None,
    soak: Annotated[bool, typer.Option(help="long run: RSS slope per process")] = False,
    sweep: Annotated[bool, typer.Option(help="N in 1..3 x F in 5, 10, 20; verdict")] = False,
    sample_s: Annotated[
        float | None, typer.Option(help="CPU/RSS sampling period [1; soak 5]")
    ] = None,
    time_budget_s: Annotated[float, typer.Option(help="bound of a whole sweep")] = 1800.0,
    runs: Annotated[str, typer.Option(help="where run directories go")] = "runs",
) -> None:
    """N cells on one router, each servoing, K viewers per stereo stream at F fps."""
    from vservo.cli.bench_tables import print_load_result, print_sweep
    from vservo.lab.bench.load import (
        FLAT_SLOPE_MB_MIN,
        LoadBudget,
        LoadOptions,
        run_load,
        run_sweep,
    )
    from vservo.runtime.rundir import make_run_dir

    opts = LoadOptions(cells, viewers, fps, duration_s, soak, sweep, sample_s, time_budget_s, runs)
    try:
        opts.check()
    except ConfigError as exc:
        raise typer.BadParameter(str(exc)) from None
    run_dir = make_run_dir(runs, "bench-load")
    budget = LoadBudget.paper()
    load_console.print(
        f"run directory {run_dir}; paper budget at p99: cycle {budget.cycle_ms:.0f} ms,"
        f" cycle without motion {budget.overhead_ms:.0f} ms"
    )
    progress = StatusLine(load_console)
    if sweep:
        try:
            sw = run_sweep(opts, run_dir, budget, progress)
        finally:
            progress.status(None)
        print_sweep(sw.results, sw.summary, load_console)
        load_console.print(f"wrote {run_dir}/report.json and sweep.png")
        return
    try:
        lr = run_load(opts, run_dir, budget, progress)
    finally:
        progress.status(None)
    print_load_result(lr.result, soak, load_console)
    if "soak_verdict" in lr.result:
        sv = lr.result["soak_verdict"]
        load_console.print(
            ("[green]memory flat[/]" if sv["flat"] else "[red]memory grows[/]")
            + f": largest RSS slope after warm-up {sv['worst_slope_mb_per_min']:.2f} MB/min"
            f" ({sv['worst_process']}), threshold {FLAT_SLOPE_MB_MIN} MB/min"
        )
    load_console.print(f"wrote {run_dir}/report.json and cpu_mem.png")
    if not lr.ok:
        raise typer.Exit(1)
