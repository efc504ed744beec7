"""The three kinds of load run: one configuration, a soak, a sweep.

:func:`run_load` runs one configuration (``--soak``: a long one, with the memory verdict)
and writes ``report.json`` and ``cpu_mem.png``; :func:`run_sweep` runs N in
:data:`~vservo.lab.bench.load.config.SWEEP_CELLS` x F in
:data:`~vservo.lab.bench.load.config.SWEEP_FPS` within a time budget and writes
``report.json`` and ``sweep.png``. Both return what they measured; neither prints.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

from vservo.lab.bench.load.config import (
    SWEEP_CELLS,
    SWEEP_FPS,
    LoadBudget,
    LoadConfig,
    LoadOptions,
    LoadProgress,
    NullProgress,
)
from vservo.lab.bench.load.configrun import run_config
from vservo.lab.bench.load.report import plot_series, plot_sweep, sweep_report, write_json
from vservo.lab.bench.load.verdict import soak_verdict, sweep_summary

__all__ = ["LoadRun", "SweepRun", "run_load", "run_sweep"]


@dataclass(frozen=True)
class LoadRun:
    """A load or soak run: its result document (``report.json``) and where it went."""

    run_dir: str
    result: dict[str, Any]
    soak: bool
    report_path: str

    @property
    def ok(self) -> bool:
        return bool(self.result.get("ok"))


@dataclass(frozen=True)
class SweepRun:
    """A sweep: every configuration's result in the order run, and the summary."""

    run_dir: str
    results: list[dict[str, Any]]
    summary: dict[str, Any]
    report_path: str


def run_load(
    opts: LoadOptions, run_dir: str, budget: LoadBudget, progress: LoadProgress | None = None
) -> LoadRun:
    """One configuration (``opts.soak``: the soak) into ``run_dir``; writes the report."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    cal_dir = os.path.join(run_dir, "calibration")
    label = "soak" if opts.soak else "load"
    res = run_config(opts.config(), run_dir, cal_dir, budget, label, progress)
    res["soak"] = opts.soak
    if opts.soak and res.get("ok"):
        res["soak_verdict"] = soak_verdict(res)
    if res.get("ok"):
        plot_series(res, os.path.join(run_dir, "cpu_mem.png"))
    path = os.path.join(run_dir, "report.json")
    write_json(path, res)
    return LoadRun(run_dir, res, opts.soak, path)


def run_sweep(
    opts: LoadOptions, run_dir: str, budget: LoadBudget, progress: LoadProgress | None = None
) -> SweepRun:
    """N in SWEEP_CELLS x F in SWEEP_FPS, cheap first, within ``opts.time_budget_s``.

    Every configuration runs, even above one that fails: the table is the measurement
    (how the times grow with N and F), the verdict only reads it. What would not finish
    within the time budget is skipped and marked so.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    prog = progress or NullProgress()
    cal_dir = os.path.join(run_dir, "calibration")
    dur, smp = opts.load_s, opts.sample_period_s
    t0 = time.monotonic()
    results: list[dict[str, Any]] = []
    for n in SWEEP_CELLS:
        for f in SWEEP_FPS:
            label = f"[N={n} F={f:g}]"
            cfg = LoadConfig(n, opts.viewers, f, dur, smp)
            # A configuration's wall time: start-up, calibration, load, stop.
            if time.monotonic() - t0 + dur + 40.0 * n > opts.time_budget_s:
                why = "skipped: sweep time budget"
                results.append(
                    {
                        "config": cfg.__dict__,
                        "ok": False,
                        "skipped": True,
                        "verdict": {"holds": False, "holds_without_motion": False, "why": why},
                    }
                )
                continue
            sub = os.path.join(run_dir, f"n{n}-f{f:g}")
            res = run_config(cfg, sub, cal_dir, budget, label, prog)
            if res.get("ok"):
                plot_series(res, os.path.join(sub, "cpu_mem.png"))
            prog.config_done(label, res)
            results.append(res)
    summary = sweep_summary(results, budget)
    plot_sweep(results, budget, os.path.join(run_dir, "sweep.png"))
    path = os.path.join(run_dir, "report.json")
    write_json(
        path, sweep_report(results, summary, opts.viewers, dur, budget, time.monotonic() - t0)
    )
    return SweepRun(run_dir, results, summary, path)
