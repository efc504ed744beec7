"""The latency benchmark: the servo cycle split by stage against a budget profile.

Runs the stereo servo task of Section 10 (hand tip onto the light spot, stacked Jacobian)
from seeded random start places until ``cycles`` cycles are collected, and reports per
stage p50, p95, p99 and max beside the profile's budget (vservo/cell/budgets.toml), within or
over; writes JSON, a PNG of the stacked stage times per cycle, and a Rerun recording of the
stage times as time series. ``vservo bench latency`` (:mod:`vservo.cli.bench`) prints it.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from vservo.cell import WORKING_SPACE
from vservo.cell.latency import STAGES, Budget, StageRow, check, rows_json
from vservo.errors import CalibrationError, ConfigError
from vservo.runtime.rundir import make_run_dir

__all__ = ["LatencyResult", "TaskCallback", "collect_cycles", "run_latency", "validate",
           "write_report"]

TaskCallback = Callable[[int, str, int], None]
"""Told after each servo task: its number (from 1), ``ok`` or the job's message, and the
cycles collected so far."""


def validate(cycles: int) -> None:
    """Refuse a bad ``--cycles`` before anything starts (:class:`ConfigError`)."""
    if cycles < 1:
        raise ConfigError("--cycles must be >= 1")


def collect_cycles(lab: Any, run_dir: str, cycles: int, *, seed: int = 0, s: float = 0.5,
                   calibration: str | None = None,
                   on_task: TaskCallback | None = None) -> list[dict[str, float]]:
    """Run servo tasks until ``cycles`` stage records (ms per stage) are collected.

    ``lab`` is a :class:`vservo.lab.lab.Lab` (a client and the light spot). Without
    ``calibration`` the cell is calibrated first (8 corner samples, no axes); a failed
    calibration raises :class:`CalibrationError`.
    """
    rng = np.random.default_rng(seed)
    cal = calibration or os.path.join(run_dir, "calibration_bench.json")
    if calibration is None:
        reply = lab.client.job("calibrate", {"samples": 8, "output": cal, "axes": False},
                               run_dir=run_dir)
        if not reply.ok:
            raise CalibrationError(f"calibration failed: {reply.message}")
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
        if on_task is not None:
            on_task(tasks, "ok" if reply.ok else reply.message, len(out))
    lab.light_spot(None)
    return out[:cycles]


@dataclass(frozen=True)
class LatencyResult:
    """One latency run: the stage records, their rows against the budget, the files."""

    run_dir: str
    budget: Budget
    samples: list[dict[str, float]]
    rows: list[StageRow]
    title: str
    wall_s: float

    @property
    def over(self) -> list[str]:
        """The stages over budget at the profile's percentile."""
        return [r.stage for r in self.rows if r.within is False]


def run_latency(budget: Budget, cycles: int = 60, *, connect: str = "", cell: str = "sim",
                seed: int = 0, runs: str = "runs",
                on_status: Callable[[str | None], None] | None = None,
                on_task: TaskCallback | None = None) -> LatencyResult:
    """Measure ``cycles`` servo cycles on a running cell (``connect``) or on one started for
    the run, check them against ``budget`` and write ``latency.json``, ``latency.png`` and
    ``latency.rrd`` to a fresh ``<runs>/<stamp>-bench-latency-<profile>``.

    ``on_status`` is told "starting the cell ..." while a cell starts, then ``None`` (maybe
    more than once).
    """
    validate(cycles)
    from vservo.lab.lab import lab as make_lab

    run_dir = make_run_dir(runs, f"bench-latency-{budget.profile}")
    t0 = time.monotonic()
    notify = on_status or _quiet
    if not connect:
        notify("starting the cell ...")
    try:
        with make_lab(run_dir, connect or None, cell) as lb:
            notify(None)
            samples = collect_cycles(lb, run_dir, cycles, seed=seed, on_task=on_task)
    finally:
        notify(None)
    rows = check(samples, budget)
    title = (f"servo cycle by stage, {len(samples)} cycles, profile {budget.profile!r}"
             f" (p{budget.percentile:.0f} vs budget)")
    res = LatencyResult(run_dir, budget, samples, rows, title, round(time.monotonic() - t0, 1))
    write_report(res)
    return res


def _quiet(_text: str | None) -> None:
    pass


def write_report(res: LatencyResult) -> None:
    """``latency.json``, ``latency.png`` and ``latency.rrd`` in ``res.run_dir``."""
    report = {"profile": res.budget.profile, "description": res.budget.description,
              "cycles": len(res.samples), "wall_s": res.wall_s, "rows": rows_json(res.rows),
              "samples": res.samples}
    with open(os.path.join(res.run_dir, "latency.json"), "w") as fh:
        json.dump(report, fh, indent=1)
    _plot(res.samples, os.path.join(res.run_dir, "latency.png"), res.title)
    _rerun(res.samples, os.path.join(res.run_dir, "latency.rrd"))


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
