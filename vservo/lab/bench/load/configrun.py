"""One configuration of a load run: N cells on one router, K viewers each, F fps.

:func:`run_config` starts the cells (the first :class:`~vservo.launch.launcher.CellLauncher`
runs the router, the others join it), calibrates those without a calibration file, starts
one viewer process per cell, samples every process, runs each cell's servo loop for the
configured time, stops everything and returns the result document (the figures of
``report.json``, with its verdict).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np

from vservo.errors import VservoError
from vservo.lab.bench.load.cellrun import CellRun, calibrate_cell, image_health
from vservo.lab.bench.load.config import (
    CAL_TIMEOUT_S,
    JOB_TIMEOUT_S,
    LoadBudget,
    LoadConfig,
    LoadProgress,
    NullProgress,
)
from vservo.lab.bench.load.sampler import ProcSampler
from vservo.lab.bench.load.verdict import nz, verdict
from vservo.launch.launcher import CellLauncher, die_with_parent, free_port

__all__ = ["VIEWER_MODULE", "run_config", "viewer_command"]

VIEWER_MODULE = "vservo.lab.bench.load.viewer"
"""The viewer process's module, run with ``python -m`` (not imported here: it is a process)."""


def run_config(
    cfg: LoadConfig,
    out_dir: str,
    cal_dir: str,
    budget: LoadBudget,
    label: str = "",
    progress: LoadProgress | None = None,
) -> dict[str, Any]:
    """Start N cells on one router, load them for ``cfg.duration_s``, stop, report.

    Never raises for a configuration that fails to run: the result says ``ok: False`` and
    why (``error``), and ``progress.failed`` is told.
    """
    prog = progress or NullProgress()
    os.makedirs(out_dir, exist_ok=True)
    os.makedirs(cal_dir, exist_ok=True)
    launchers: list[CellLauncher] = []
    viewers: list[subprocess.Popen[bytes]] = []
    sampler: ProcSampler | None = None
    stop = threading.Event()
    t_start = time.monotonic()
    result: dict[str, Any] = {
        "config": cfg.__dict__ | {"label": label},
        "budget_ms": budget.as_json(),
        "ok": False,
    }
    try:
        runs = _start_cells(cfg, out_dir, cal_dir, label, launchers, prog)
        endpoint = launchers[0].endpoint
        result["endpoint"] = endpoint
        _calibrate(runs, endpoint, label, prog)
        _start_viewers(cfg, runs, endpoint, viewers)
        sampler = ProcSampler(
            _pids(launchers, runs, viewers),
            cfg.sample_s,
            max_samples=int(cfg.duration_s / cfg.sample_s) + 200,
        )
        sampler.start()

        # Image server counters at the start, so the report counts the load window only.
        health0 = {r.cell: image_health(endpoint, r.cell) for r in runs}
        result["load_s"] = _load(cfg, runs, endpoint, stop, label, prog)
        sampler.stop()
        _stop_viewers(viewers)
        result["cells"] = [_cell_row(r, endpoint, health0[r.cell], launchers) for r in runs]
        result["processes"] = sampler.summary()
        result["series"] = sampler.series()
        result["cpu_pct"] = _cpu(result)
        result["ok"] = True
    except (VservoError, TimeoutError, RuntimeError, OSError) as exc:
        result["error"] = f"{type(exc).__name__}: {exc}"
        prog.failed(label, result["error"])
    finally:
        stop.set()
        if sampler is not None:
            sampler.stop()
        for v in viewers:
            if v.poll() is None:
                v.kill()
                v.wait(timeout=5.0)
        # The joined cells first, the router's launcher last.
        for lch in reversed(launchers):
            lch.stop()
    result["wall_s"] = time.monotonic() - t_start
    result["verdict"] = verdict(result, budget)
    return result


def _start_cells(
    cfg: LoadConfig,
    out_dir: str,
    cal_dir: str,
    label: str,
    launchers: list[CellLauncher],
    prog: LoadProgress,
) -> list[CellRun]:
    """Start ``cfg.cells`` cells on one router (appended to ``launchers`` as they start,
    so that the caller stops what did start)."""
    port = free_port()
    runs: list[CellRun] = []
    for i in range(cfg.cells):
        cell = f"load{i}"
        lch = CellLauncher(
            os.path.join(out_dir, cell),
            port=port,
            cell=cell,
            fps=cfg.fps,
            record=False,
            router=(i == 0),
        )
        launchers.append(lch)
        prog.status(f"{label} starting cell {cell} ...")
        try:
            lch.start(timeout_s=120.0)
        finally:
            prog.status(None)
        runs.append(CellRun(cell, lch.run_dir, os.path.join(cal_dir, f"{cell}.json")))
    return runs


def _calibrate(runs: list[CellRun], endpoint: str, label: str, prog: LoadProgress) -> None:
    """Calibrate the cells not calibrated yet, in parallel.

    The file stays valid for the later configurations of a sweep: the same simulated cell,
    the head never moves (servo_spot warns if it did).
    """
    todo = [r for r in runs if not os.path.exists(r.cal_path)]
    cal_errors: dict[str, str] = {}

    def cal(r: CellRun) -> None:
        # Twice: a single move halted by a watchdog on a busy machine should not cost
        # the whole configuration (the error of the last attempt is reported).
        for _ in range(2):
            cal_errors[r.cell] = calibrate_cell(endpoint, r.cell, r.cal_path, r.run_dir)
            if not cal_errors[r.cell]:
                return

    ths = [threading.Thread(target=cal, args=(r,), daemon=True) for r in todo]
    prog.status(f"{label} calibrating {', '.join(r.cell for r in todo)} ...")
    try:
        for th in ths:
            th.start()
        for th in ths:
            th.join(CAL_TIMEOUT_S + 10.0)
    finally:
        prog.status(None)
    bad = {c: e for c, e in cal_errors.items() if e}
    if bad:
        raise VservoError(f"calibration failed: {bad}")


def _start_viewers(
    cfg: LoadConfig, runs: list[CellRun], endpoint: str, viewers: list[subprocess.Popen[bytes]]
) -> None:
    """One viewer process per cell with ``cfg.viewers`` sessions (none when K = 0),
    appended to ``viewers`` as they start, so that the caller stops what did start."""
    for r in runs:
        out = os.path.join(r.run_dir, "viewers.json")
        if os.path.exists(out):
            os.remove(out)
        if cfg.viewers > 0:
            argv = viewer_command(
                endpoint, r.cell, cfg.viewers, cfg.fps, out, cfg.duration_s + 300.0
            )
            with open(os.path.join(r.run_dir, "viewers.log"), "ab") as logf:
                viewers.append(
                    subprocess.Popen(
                        argv,
                        stdout=logf,
                        stderr=subprocess.STDOUT,
                        stdin=subprocess.DEVNULL,
                        preexec_fn=die_with_parent,
                    )
                )


def viewer_command(
    endpoint: str, cell: str, k: int, fps: float, out: str, max_s: float
) -> list[str]:
    """The argv that starts a viewer process (:mod:`.viewer`) with this interpreter."""
    return [
        sys.executable,
        "-m",
        VIEWER_MODULE,
        "--connect",
        endpoint,
        "--cell",
        cell,
        "--k",
        str(k),
        "--fps",
        str(fps),
        "--out",
        out,
        "--max-s",
        str(max_s),
    ]


def _pids(
    launchers: list[CellLauncher], runs: list[CellRun], viewers: list[subprocess.Popen[bytes]]
) -> dict[str, int]:
    """The processes to sample, by name: router, bench, ``<cell>/<service>``, viewers."""
    pids = {"router": launchers[0].procs["router"].pid, "bench": os.getpid()}
    for lch in launchers:
        for name, p in lch.procs.items():
            if name != "router":
                pids[f"{lch.cell}/{name}"] = p.pid
    for r, v in zip(runs, viewers, strict=False):
        pids[f"{r.cell}/viewers"] = v.pid
    return pids


def _load(
    cfg: LoadConfig,
    runs: list[CellRun],
    endpoint: str,
    stop: threading.Event,
    label: str,
    prog: LoadProgress,
) -> float:
    """Every cell's servo loop for ``cfg.duration_s``; the seconds the load took."""
    deadline = time.monotonic() + cfg.duration_s
    loops = [
        threading.Thread(target=r.loop, args=(endpoint, deadline, stop), daemon=True)
        for r in runs
    ]
    for th in loops:
        th.start()
    t_load = time.monotonic()
    prog.status(f"{label} loading for {cfg.duration_s:.0f} s ...")
    try:
        while time.monotonic() < deadline:
            time.sleep(min(2.0, max(0.0, deadline - time.monotonic())))
            done = sum(len(r.cycles) for r in runs)
            prog.status(
                f"{label} loading: {time.monotonic() - t_load:.0f}/{cfg.duration_s:.0f} s,"
                f" {done} servo cycles"
            )
        for th in loops:  # the running jobs finish (bounded by the job time-out)
            th.join(JOB_TIMEOUT_S + 30.0)
    finally:
        prog.status(None)
    return time.monotonic() - t_load


def _stop_viewers(viewers: list[subprocess.Popen[bytes]]) -> None:
    """SIGTERM (each writes its counts), then a kill for any that does not exit."""
    for v in viewers:
        v.send_signal(signal.SIGTERM)
    for v in viewers:
        try:
            v.wait(timeout=15.0)
        except subprocess.TimeoutExpired:
            v.kill()


def _cell_row(
    r: CellRun, endpoint: str, health0: dict[str, int], launchers: list[CellLauncher]
) -> dict[str, Any]:
    """A cell's figures: its servo loop, image server counters over the load, its viewers'
    counts and the processes of the cell that exited."""
    row = r.summary()
    h1 = image_health(endpoint, r.cell)
    row["image_server"] = {k: v - health0.get(k, 0) for k, v in h1.items()}
    path = os.path.join(r.run_dir, "viewers.json")
    if os.path.exists(path):
        with open(path) as fh:
            vdoc = json.load(fh)
        row["viewers"] = vdoc["viewers"]
        row["viewers_elapsed_s"] = vdoc["elapsed_s"]
    row["exited"] = [
        {"name": e.name, "rc": e.returncode}
        for lch in launchers
        if lch.cell == r.cell
        for e in lch.events
    ]
    return row


def _cpu(result: dict[str, Any]) -> dict[str, float]:
    """CPU (% of one core) of this run's processes, of the whole machine and of the rest.

    The rest is the processes not of this run (other tests, experiments): the machine is
    shared, and this says how much the figures are disturbed.
    """
    mc = result["series"]["machine_cpu_pct"]
    ours = sum(nz(p["cpu_mean_pct"]) for p in result["processes"].values())
    return {
        "ours": ours,
        "machine": float(np.mean(mc)) if mc else math.nan,
        "others": float(np.mean(mc)) - ours if mc else math.nan,
        "capacity": 100.0 * (os.cpu_count() or 1),
    }
