"""``vservo bench load``: several cells on one router, extra viewers, a soak mode.

N independent cells (``load0``, ``load1``, ...: each its own key space, world and five
services) share ONE router: the first :class:`~vservo.launch.launcher.CellLauncher` runs it, the
others join it (``router=False``). Each cell is calibrated once (``calibrate``, 8 corner
samples, matrices only: ``servo_spot`` needs nothing else) and then runs the stereo servo
task, ``servo_spot``, in a loop from alternating start places for the whole run. K viewer
sessions per cell (one viewer process per cell, K Zenoh sessions in it, so the router
fans every frame out K more times) subscribe to the stereo stream at F frames per second
and count what they miss (gaps in ``frame_seq``) and what arrives stale (older than one
frame period). A sampler reads every process's CPU and RSS with psutil.

The result gives per cell the servo cycle's p50/p99 (and each stage's, from the controller's
``stages_ms``), the frames dropped and stale, and per process CPU and memory; it goes to
``report.json`` and ``cpu_mem.png`` in ``runs/<timestamp>-bench-load/``.

* sweep: N in 1..3 and F in 5, 10, 20 within a time budget; which loads hold the paper
  budget (``vservo/cell/budgets.toml``, profile ``paper``) at p99, by two criteria: the
  whole servo cycle within 0.5 s, and the cycle without its motion within the 0.2 s the
  budget leaves beside the motion's 0.3 s (perception, transport, computation, command:
  the part the load decides). Every configuration runs (what would overrun the time budget
  is skipped). A failed job or move (a watchdog halting the arm, say) or an exited process
  fails a configuration whatever its times. The CPU taken by processes outside the run is
  reported beside each configuration.
* soak: one configuration for 600 s by default, RSS sampled every 5 s; per process the RSS
  slope (MB per minute, least squares after a warm-up) and the maximum, to show that no
  message queue grows without bound.

A benchmark, not a test: its figures depend on the machine and on whatever else runs.

Modules, in the order of a run: :mod:`.config` (options, budget, progress callbacks),
:mod:`.cellrun` (one cell's calibration and servo loop), :mod:`.viewer` (the viewer process,
``python -m vservo.lab.bench.load.viewer``), :mod:`.sampler` (CPU and RSS),
:mod:`.configrun` (one configuration), :mod:`.verdict` (what the figures say),
:mod:`.sweep` (load, soak, sweep), :mod:`.report` (JSON and plots). The command line and
its tables are in :mod:`vservo.cli.bench`.
"""

from __future__ import annotations

from vservo.lab.bench.load.cellrun import CellRun, SpotScene, cycles_from_result
from vservo.lab.bench.load.config import (
    FLAT_SLOPE_MB_MIN,
    SWEEP_CELLS,
    SWEEP_FPS,
    LoadBudget,
    LoadConfig,
    LoadOptions,
    LoadProgress,
    NullProgress,
    validate,
)
from vservo.lab.bench.load.configrun import run_config
from vservo.lab.bench.load.report import STAGE_ORDER
from vservo.lab.bench.load.sweep import LoadRun, SweepRun, run_load, run_sweep
from vservo.lab.bench.load.verdict import (
    fmt,
    frames,
    nz,
    soak_verdict,
    sweep_summary,
    verdict,
)

__all__ = [
    "FLAT_SLOPE_MB_MIN",
    "STAGE_ORDER",
    "SWEEP_CELLS",
    "SWEEP_FPS",
    "CellRun",
    "LoadBudget",
    "LoadConfig",
    "LoadOptions",
    "LoadProgress",
    "LoadRun",
    "NullProgress",
    "SpotScene",
    "SweepRun",
    "cycles_from_result",
    "fmt",
    "frames",
    "nz",
    "run_config",
    "run_load",
    "run_sweep",
    "soak_verdict",
    "sweep_summary",
    "validate",
    "verdict",
]
