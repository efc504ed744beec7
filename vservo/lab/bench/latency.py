"""``vservo bench latency``: the servo cycle split by stage against a budget profile.

Runs the stereo servo task of Section 10 (hand tip onto the light spot, stacked Jacobian)
from seeded random start places until ``--cycles`` cycles are collected, and reports per
stage p50, p95, p99 and max beside the profile's budget (vservo/cell/budgets.toml), within or
over; writes JSON, a PNG of the stacked stage times per cycle, and a Rerun recording of the
stage times as time series.
"""

from __future__ import annotations

import json
import math
import os
import time
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from vservo.cell import WORKING_SPACE
from vservo.cell.latency import STAGES, StageRow, check, get_budget, rows_json
from vservo.lab.bench import bench_app

console = Console(stderr=True)


def collect_cycles(lab: Any, run_dir: str, cycles: int, *, seed: int = 0, s: float = 0.5,
                   calibration: str | None = None) -> list[dict[str, float]]:
    """Run servo tasks until ``cycles`` stage records are collected."""
    rng = np.random.default_rng(seed)
    cal = calibration or os.path.join(run_dir, "calibration_bench.json")
    if calibration is None:
        reply = lab.client.job("calibrate", {"samples": 8, "output": cal, "axes": False},
                               run_dir=run_dir)
        if not reply.ok:
            raise typer.BadParameter(f"calibration failed: {reply.message}")
    goal = np.array(WORKING_SPACE.centre_base_m)
    out: list[dict[str, float]] = []
    tasks = 0
    deadline = time.monotonic() + max(120.0, cycles * 3.0)
    while len(out) < cycles and time.monotonic() < deadline:
        start = rng.uniform(WORKING_SPACE.lo, WORKING_SPACE.hi)
        lab.light_spot(None)
        lab.client.move_to(start)
        lab.light_spot(goal)
        reply = lab.client.job("servo_spot", {"calibration": cal, "s": s, "eta": 0.3,
                                              "max_cycles": 15}, run_dir=run_dir)
        tasks += 1
        path = os.path.join(run_dir, "servo_spot.json")
        if os.path.exists(path):
            with open(path) as fh:
                stages = json.load(fh).get("stages_ms", [])
            out += [st for st in stages if "cycle" in st or "motion" in st]
            os.replace(path, os.path.join(run_dir, f"servo_spot_{tasks:03d}.json"))
        console.print(f"task {tasks}: {'ok' if reply.ok else reply.message}; {len(out)} cycles")
    lab.light_spot(None)
    return out[:cycles]


def _plot(samples: list[dict[str, float]], path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [s[0] for s in STAGES]
    x = np.arange(len(samples))
    bottom = np.zeros(len(samples))
    fig, ax = plt.subplots(figsize=(10, 4.5))
    cmap = plt.get_cmap("tab10")
    for i, n in enumerate(names):
        v = np.array([s.get(n, 0.0) for s in samples])
        ax.bar(x, v, bottom=bottom, width=0.9, label=n, color=cmap(i % 10))
        bottom += v
    ax.axhline(500, color="k", ls="--", lw=1, label="paper cycle 0.5 s")
    ax.set_xlabel("servo cycle")
    ax.set_ylabel("ms")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=3, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _rerun(samples: list[dict[str, float]], path: str) -> None:
    import rerun as rr

    rec = rr.RecordingStream("vservo-bench-latency")
    rec.save(path)
    for i, s in enumerate(samples):
        rec.set_time("cycle", sequence=i)
        for k, v in s.items():
            if math.isfinite(v):
                rec.log(f"latency/{k}", rr.Scalars(v))
    rec.flush()


def print_rows(rows: list[StageRow], title: str) -> None:
    t = Table(title=title)
    for c in ("stage", "n", "p50 ms", "p95 ms", "p99 ms", "max ms", "budget ms", "verdict"):
        t.add_column(c, justify="right" if c != "stage" else "left")
    for r in rows:
        verdict = "-" if r.within is None else ("[green]within[/]" if r.within else "[red]OVER[/]")
        t.add_row(r.stage, str(r.n), *(f"{v:.1f}" for v in (r.p50, r.p95, r.p99, r.max)),
                  "-" if r.budget_ms is None else f"{r.budget_ms:.0f}", verdict)
    Console().print(t)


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
    if cycles < 1:
        raise typer.BadParameter("--cycles must be >= 1")
    budget = get_budget(profile)
    from vservo.lab.lab import lab as make_lab

    run_dir = os.path.join(runs, time.strftime("%Y%m%d-%H%M%S") + f"-bench-latency-{profile}")
    os.makedirs(run_dir, exist_ok=True)
    t0 = time.monotonic()
    with make_lab(run_dir, connect or None, cell, console=console) as lb:
        samples = collect_cycles(lb, run_dir, cycles, seed=seed)
    rows = check(samples, budget)
    title = (f"servo cycle by stage, {len(samples)} cycles, profile {profile!r}"
             f" (p{budget.percentile:.0f} vs budget)")
    print_rows(rows, title)
    report = {"profile": profile, "description": budget.description, "cycles": len(samples),
              "wall_s": round(time.monotonic() - t0, 1), "rows": rows_json(rows),
              "samples": samples}
    with open(os.path.join(run_dir, "latency.json"), "w") as fh:
        json.dump(report, fh, indent=1)
    _plot(samples, os.path.join(run_dir, "latency.png"), title)
    _rerun(samples, os.path.join(run_dir, "latency.rrd"))
    console.print(f"results: {run_dir}/latency.json, latency.png, latency.rrd")
    over = [r.stage for r in rows if r.within is False]
    if over:
        console.print(f"[red]over budget:[/] {', '.join(over)}")
    raise typer.Exit(1 if over else 0)
