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

It prints per cell the servo cycle's p50/p99 (and each stage's, from the controller's
``stages_ms``), the frames dropped and stale, and per process CPU and memory; and writes
``report.json`` and ``cpu_mem.png`` to ``runs/<timestamp>-bench-load/``.

* ``--sweep``: N in 1..3 and F in 5, 10, 20 within ``--time-budget-s``; prints which loads
  hold the paper budget (``vservo/cell/budgets.toml``, profile ``paper``) at p99, by two
  criteria: the whole servo cycle within 0.5 s, and the cycle without its motion within
  the 0.2 s the budget leaves beside the motion's 0.3 s (perception, transport,
  computation, command: the part the load decides). Every configuration runs (what
  would overrun the time budget is skipped). A failed job or move (a watchdog halting
  the arm, say) or an exited process fails a configuration whatever its times. The CPU
  taken by processes outside the run is reported beside each configuration.
* ``--soak``: one configuration for ``--duration-s`` (600 by default), RSS sampled every
  ``--sample-s``; per process the RSS slope (MB per minute, least squares after a warm-up)
  and the maximum, to show that no message queue grows without bound.

A benchmark, not a test: its figures depend on the machine and on whatever else runs.
``python -m vservo.lab.bench.load --viewer ...`` is the viewer process (started by the bench).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from protocol.bus import Bus, BusConfig, RemoteError, RequestTimeout
from protocol.keys import CellKeys
from protocol.messages import Health, Ping, StereoFrame
from vservo.errors import VservoError
from vservo.lab.bench import bench_app

# Wide tables also when the output goes to a file (rich would wrap them at 80 columns).
console = Console(stderr=True, width=None if sys.stderr.isatty() else 150)

SWEEP_CELLS = (1, 2, 3)
SWEEP_FPS = (5.0, 10.0, 20.0)
DEFAULT_CYCLE_BUDGET_MS = 500.0
DEFAULT_MOTION_BUDGET_MS = 300.0
"""The paper profile's cycle and motion budgets, used when ``vservo/cell/budgets.toml`` cannot
be read."""
START_OFFSETS_M = ((0.06, -0.12, 0.05), (-0.06, 0.12, -0.05))
"""Start places of the servo relative to the light spot, alternated job by job (both
inside the working space when the spot is at its centre)."""
JOB_TIMEOUT_S = 90.0
CAL_TIMEOUT_S = 300.0
AGE_BIN_MS = 0.5
AGE_BINS = 8000
"""Frame ages go to a fixed histogram (0.5 ms bins up to 4 s, plus overflow) so that a
viewer's own memory stays flat however long the run: it must not fake a leak."""
WARMUP_FRACTION = 0.2
WARMUP_MAX_S = 60.0
"""RSS slopes are fitted after the warm-up (imports, first allocations, caches)."""
FLAT_SLOPE_MB_MIN = 1.0
"""A process counts as flat when its RSS grows by less than this after the warm-up."""


# ------------------------------------------------------------------ viewer process


class FrameCounter:
    """One viewer's account of the stereo stream, in constant memory."""

    def __init__(self, period_s: float) -> None:
        self.period_ns = int(period_s * 1e9)
        self.received = 0
        self.dropped = 0
        self.late = 0
        self.duplicates = 0
        self.stale = 0
        self.bytes = 0
        self.last_seq = -1
        self.recent: deque[int] = deque(maxlen=512)
        self.hist = np.zeros(AGE_BINS + 1, dtype=np.int64)
        self.max_age_ms = 0.0
        self.lock = threading.Lock()

    def on_frame(self, msg: StereoFrame) -> None:
        age_ns = time.time_ns() - msg.header.stamp_ns
        seq = msg.frame_seq
        with self.lock:
            self.received += 1
            self.bytes += len(msg.left.data) + len(msg.right.data)
            if self.last_seq < 0:
                pass  # frames before the viewer joined are not drops
            elif seq > self.last_seq:
                self.dropped += seq - self.last_seq - 1
            elif seq in self.recent:
                self.duplicates += 1
            else:
                # Counted as a gap when a newer frame overtook it; it did arrive.
                self.late += 1
                self.dropped -= 1
            self.recent.append(seq)
            self.last_seq = max(self.last_seq, seq)
            if age_ns > self.period_ns:
                self.stale += 1
            age_ms = age_ns * 1e-6
            self.max_age_ms = max(self.max_age_ms, age_ms)
            self.hist[min(AGE_BINS, max(0, int(age_ms / AGE_BIN_MS)))] += 1

    def summary(self) -> dict[str, Any]:
        with self.lock:
            return {
                "received": self.received,
                "dropped": max(0, self.dropped),
                "late": self.late,
                "duplicates": self.duplicates,
                "stale": self.stale,
                "bytes": self.bytes,
                "age_ms": _hist_percentiles(self.hist, (50, 99)) | {"max": self.max_age_ms},
            }


def _hist_percentiles(hist: np.ndarray, pcts: Sequence[float]) -> dict[str, float]:
    total = int(hist.sum())
    if total == 0:
        return {f"p{p:g}": math.nan for p in pcts}
    cum = np.cumsum(hist)
    return {
        f"p{p:g}": float((np.searchsorted(cum, p / 100.0 * total) + 0.5) * AGE_BIN_MS) for p in pcts
    }


def _viewer_main(argv: Sequence[str]) -> int:
    """K viewer sessions on one cell's stereo stream until SIGTERM; stats to ``--out``."""
    ap = argparse.ArgumentParser(prog="python -m vservo.lab.bench.load --viewer")
    ap.add_argument("--viewer", action="store_true")
    ap.add_argument("--connect", required=True)
    ap.add_argument("--cell", required=True)
    ap.add_argument("--k", type=int, required=True)
    ap.add_argument("--fps", type=float, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--max-s", type=float, default=3600.0)
    a = ap.parse_args(argv)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    keys = CellKeys(a.cell)
    counters = [FrameCounter(1.0 / a.fps) for _ in range(a.k)]
    buses: list[Bus] = []
    t0 = time.monotonic()
    try:
        for i, c in enumerate(counters):
            # One session per viewer: the router sends each its own copy of every frame,
            # as it would to K separate viewer or recorder processes.
            bus = Bus(BusConfig(connect=(a.connect,)), keys, f"viewer{i}")
            buses.append(bus)
            bus.subscribe(keys.stereo_frames, StereoFrame, c.on_frame, depth=8)
        stop.wait(a.max_s)
    finally:
        for bus in buses:
            bus.close()
        elapsed = time.monotonic() - t0
        out = {"cell": a.cell, "elapsed_s": elapsed, "viewers": [c.summary() for c in counters]}
        tmp = a.out + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(out, fh)
        os.replace(tmp, a.out)
    return 0


# ------------------------------------------------------------------ sampling


class ProcSampler:
    """CPU (% of one core) and RSS (MB) of named pids every ``period_s``, in a thread."""

    def __init__(self, pids: dict[str, int], period_s: float, max_samples: int) -> None:
        import psutil

        self.period_s = period_s
        self.max_samples = max_samples
        self.procs: dict[str, Any] = {}
        for name, pid in pids.items():
            try:
                p = psutil.Process(pid)
                p.cpu_percent(None)  # the first call only starts the interval
                self.procs[name] = p
            except psutil.Error:
                continue
        psutil.cpu_percent(None)
        self._psutil = psutil
        self.t: list[float] = []
        self.cpu: dict[str, list[float]] = {n: [] for n in self.procs}
        self.rss: dict[str, list[float]] = {n: [] for n in self.procs}
        self.machine_cpu: list[float] = []
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="load-sampler", daemon=True)

    def start(self) -> None:
        self._t0 = time.monotonic()
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self.period_s) and len(self.t) < self.max_samples:
            self.t.append(time.monotonic() - self._t0)
            # System-wide CPU (% of all cores x ncores): shows load from outside the bench.
            self.machine_cpu.append(
                self._psutil.cpu_percent(None) * (self._psutil.cpu_count() or 1)
            )
            for name, p in self.procs.items():
                try:
                    self.cpu[name].append(float(p.cpu_percent(None)))
                    self.rss[name].append(p.memory_info().rss / 1e6)
                except self._psutil.Error:
                    self.cpu[name].append(math.nan)
                    self.rss[name].append(math.nan)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=self.period_s + 2.0)

    def summary(self) -> dict[str, dict[str, float]]:
        t = np.array(self.t)
        warm = min(WARMUP_MAX_S, WARMUP_FRACTION * (t[-1] if t.size else 0.0))
        out: dict[str, dict[str, float]] = {}
        for name in self.procs:
            cpu = np.array(self.cpu[name])
            rss = np.array(self.rss[name])
            ok = np.isfinite(rss)
            row = {
                "cpu_mean_pct": _nanstat(np.nanmean, cpu),
                "cpu_max_pct": _nanstat(np.nanmax, cpu),
                "rss_start_mb": float(rss[ok][0]) if ok.any() else math.nan,
                "rss_end_mb": float(rss[ok][-1]) if ok.any() else math.nan,
                "rss_max_mb": _nanstat(np.nanmax, rss),
                "rss_slope_mb_per_min": math.nan,
                "rss_slope_after_warmup_mb_per_min": math.nan,
                "rss_slope_second_half_mb_per_min": math.nan,
            }
            if ok.sum() >= 3:
                row["rss_slope_mb_per_min"] = _slope_per_min(t[ok], rss[ok])
                late = ok & (t >= warm)
                if late.sum() >= 3:
                    row["rss_slope_after_warmup_mb_per_min"] = _slope_per_min(t[late], rss[late])
                # A step (an allocator arena, a cache filling) early in a run reads as a
                # slope over the whole run; the second half shows whether growth goes on.
                half = ok & (t >= t[-1] / 2.0)
                if half.sum() >= 3:
                    row["rss_slope_second_half_mb_per_min"] = _slope_per_min(t[half], rss[half])
            out[name] = row
        return out

    def series(self) -> dict[str, Any]:
        return {
            "t_s": self.t,
            "cpu_pct": self.cpu,
            "rss_mb": self.rss,
            "machine_cpu_pct": self.machine_cpu,
        }


def _nanstat(fn: Any, v: np.ndarray) -> float:
    return float(fn(v)) if np.isfinite(v).any() else math.nan


def _slope_per_min(t_s: np.ndarray, v: np.ndarray) -> float:
    return float(np.polyfit(t_s / 60.0, v, 1)[0])


# ------------------------------------------------------------------ one cell's servo loop


@dataclass(frozen=True)
class LoadBudget:
    """What a load must hold, at p99, from the paper profile of ``vservo/cell/budgets.toml``.

    ``cycle_ms``: the whole servo cycle (0.5 s). ``overhead_ms``: the cycle without the
    motion (cycle - motion budget): what perception, the bus and the processes may cost.
    The motion alone (minimum-jerk moves, the first, largest step of each job) can exceed
    its share whatever the load, so the second criterion is the one that load decides.
    """

    cycle_ms: float = DEFAULT_CYCLE_BUDGET_MS
    motion_ms: float = DEFAULT_MOTION_BUDGET_MS

    @property
    def overhead_ms(self) -> float:
        return self.cycle_ms - self.motion_ms

    @classmethod
    def paper(cls) -> LoadBudget:
        try:
            from vservo.cell.latency import get_budget

            st = get_budget("paper").stages_ms
        except (ImportError, VservoError):
            return cls()
        return cls(
            float(st.get("cycle", DEFAULT_CYCLE_BUDGET_MS)),
            float(st.get("motion", DEFAULT_MOTION_BUDGET_MS)),
        )


def cycles_from_result(doc: dict[str, Any]) -> list[dict[str, float]]:
    """Per servo cycle, its stage times (ms) with at least ``cycle``, from servo_spot.json.

    The controller's ``stages_ms`` (one dict per motion, from the trace stamps) is used
    where present; otherwise the cycle is the time between consecutive cycles' captures.
    """
    stages = doc.get("stages_ms")
    if not isinstance(stages, list):
        stages = [
            c["stages_ms"] for c in doc.get("cycles", []) if isinstance(c.get("stages_ms"), dict)
        ]
    out = [
        {str(k): float(v) for k, v in s.items() if isinstance(v, int | float)}
        for s in stages
        if isinstance(s, dict)
    ]
    if any("cycle" in s for s in out):
        for s in out:
            if "cycle" in s and "motion" in s:
                s["cycle_minus_motion"] = s["cycle"] - s["motion"]
        return [s for s in out if "cycle" in s]
    caps = [float(c.get("stamps", {}).get("capture_ns", math.nan)) for c in doc.get("cycles", [])]
    return [
        {"cycle": (b - a) * 1e-6}
        for a, b in itertools.pairwise(caps)
        if math.isfinite(a) and math.isfinite(b)
    ]


class SpotScene:
    """The bench's hold on one cell: a client, and the light spot set through the
    simulator's experiment-only control (as :class:`vservo.lab.lab.Lab` does).

    It keeps only the newest ground-truth state, not a history as ``Lab`` does, so that
    the harness's own memory stays flat through a soak.
    """

    def __init__(self, endpoint: str, cell: str) -> None:
        from protocol.messages import TruthState
        from vservo.runtime.client import CellClient
        from vservo.runtime.feed import Latest

        self.bus = Bus(BusConfig(connect=(endpoint,)), CellKeys(cell), "bench-load")
        try:
            self.client = CellClient(self.bus)
            self.truth: Latest[TruthState] = Latest("ground truth", stale_s=5.0)
            self.bus.subscribe(self.bus.keys.truth, TruthState, self.truth.put, latest_only=True)
            self.scene = self.bus.publisher(self.bus.keys.sim_control, "command")
            self.truth.wait_for(lambda _t: True, 15.0)
        except BaseException:
            self.bus.close()
            raise

    def light_spot(self, p_base_m: np.ndarray | None) -> None:
        from protocol.messages import SimControl

        if p_base_m is None:
            msg = SimControl(header=self.bus.header(), hide_light_spot=True)
        else:
            p = (float(p_base_m[0]), float(p_base_m[1]), float(p_base_m[2]))
            msg = SimControl(header=self.bus.header(), light_spot_base_m=p)
        self.scene.put(msg)

        def shown(t: Any) -> bool:
            spot = t.light_spot_base_m
            if p_base_m is None or spot is None:
                return p_base_m is None and spot is None
            return bool(np.allclose(spot, p_base_m, atol=1e-9))

        # Wait until the world shows it, so that the next capture sees the new scene.
        self.truth.wait_for(shown, 3.0)
        time.sleep(0.05)

    def close(self) -> None:
        self.bus.close()


@dataclass
class CellRun:
    cell: str
    run_dir: str
    cal_path: str
    jobs_ok: int = 0
    jobs_failed: int = 0
    errors: list[str] = field(default_factory=list)
    cycles: list[dict[str, float]] = field(default_factory=list)
    job_s: list[float] = field(default_factory=list)

    def loop(self, endpoint: str, deadline: float, stop: threading.Event) -> None:
        """Run ``servo_spot`` from alternating start places until ``deadline``."""
        from vservo.cell import WORKING_SPACE

        goal = np.array(WORKING_SPACE.centre_base_m)
        job_dir = os.path.join(self.run_dir, "jobs")
        os.makedirs(job_dir, exist_ok=True)
        result = os.path.join(job_dir, "servo_spot.json")
        try:
            lab = SpotScene(endpoint, self.cell)
        except (VservoError, TimeoutError) as exc:
            self.errors.append(f"lab: {exc}")
            return
        try:
            i = 0
            while time.monotonic() < deadline and not stop.is_set():
                start = goal + np.array(START_OFFSETS_M[i % 2])
                i += 1
                try:
                    lab.light_spot(None)
                    lab.client.move_to(start)
                    lab.light_spot(goal)
                    if os.path.exists(result):
                        os.remove(result)  # never read the previous job's cycles
                    t0 = time.monotonic()
                    reply = lab.client.job(
                        "servo_spot",
                        {"calibration": self.cal_path, "max_cycles": 30},
                        run_dir=job_dir,
                        timeout_s=JOB_TIMEOUT_S,
                    )
                    self.job_s.append(time.monotonic() - t0)
                    if reply.ok:
                        self.jobs_ok += 1
                    else:
                        self.jobs_failed += 1
                        self._error(reply.message)
                    if os.path.exists(result):
                        with open(result) as fh:
                            self.cycles += cycles_from_result(json.load(fh))
                except (VservoError, TimeoutError, OSError, ValueError) as exc:
                    self.jobs_failed += 1
                    self._error(f"{type(exc).__name__}: {exc}")
                    stop.wait(1.0)  # a dead peer: do not spin
        finally:
            lab.close()

    def _error(self, msg: str) -> None:
        if len(self.errors) < 20:
            self.errors.append(msg)

    def summary(self) -> dict[str, Any]:
        stages: dict[str, dict[str, float]] = {}
        names = sorted({k for c in self.cycles for k in c})
        for name in names:
            v = np.array([c[name] for c in self.cycles if name in c and math.isfinite(c[name])])
            if v.size:
                stages[name] = {
                    "n": int(v.size),
                    "p50": float(np.percentile(v, 50)),
                    "p99": float(np.percentile(v, 99)),
                    "max": float(v.max()),
                }
        return {
            "cell": self.cell,
            "jobs_ok": self.jobs_ok,
            "jobs_failed": self.jobs_failed,
            "errors": self.errors,
            "job_s_median": float(np.median(self.job_s)) if self.job_s else math.nan,
            "stages_ms": stages,
        }


# ------------------------------------------------------------------ one configuration


@dataclass(frozen=True)
class LoadConfig:
    cells: int
    viewers: int
    fps: float
    duration_s: float
    sample_s: float


def validate(cells: int, viewers: int, fps: float, duration_s: float, sample_s: float) -> None:
    """Refuse bad flags before anything starts."""
    if not 1 <= cells <= 8:
        raise typer.BadParameter(f"--cells must be 1..8 (each cell is 6 processes), got {cells}")
    if not 0 <= viewers <= 32:
        raise typer.BadParameter(f"--viewers must be 0..32, got {viewers}")
    if not (math.isfinite(fps) and 0 < fps <= 60):
        raise typer.BadParameter(f"--fps must be in (0, 60], got {fps}")
    if not (math.isfinite(duration_s) and 5 <= duration_s <= 86400):
        raise typer.BadParameter(f"--duration-s must be in [5, 86400], got {duration_s}")
    if not (math.isfinite(sample_s) and 0.2 <= sample_s <= 60):
        raise typer.BadParameter(f"--sample-s must be in [0.2, 60], got {sample_s}")


def _calibrate(endpoint: str, cell: str, cal_path: str, run_dir: str) -> str:
    """Calibrate a cell (8 corner samples, projection matrices only); '' or the error."""
    with Bus(BusConfig(connect=(endpoint,)), CellKeys(cell), "bench-load") as bus:
        from vservo.runtime.client import CellClient

        try:
            reply = CellClient(bus).job(
                "calibrate",
                {"samples": 8, "output": cal_path, "axes": False, "sharp_view": False},
                run_dir=run_dir,
                timeout_s=CAL_TIMEOUT_S,
            )
        except (VservoError, TimeoutError) as exc:
            return f"{type(exc).__name__}: {exc}"
        return "" if reply.ok else reply.message


def _image_health(endpoint: str, cell: str) -> dict[str, int]:
    with Bus(BusConfig(connect=(endpoint,)), CellKeys(cell), "bench-load") as bus:
        try:
            h = bus.request(
                bus.keys.health("image_server"),
                Ping(header=bus.header()),
                Health,
                timeout_s=3.0,
                kind="state",
            )
        except (RemoteError, RequestTimeout):
            return {}
    return {k: v for k, v in h.counters.items() if "stream" in k or "capture" in k}


def run_config(
    cfg: LoadConfig, out_dir: str, cal_dir: str, budget: LoadBudget, label: str = ""
) -> dict[str, Any]:
    """Start N cells on one router, load them for ``cfg.duration_s``, stop, report."""
    from vservo.launch.launcher import CellLauncher, _die_with_parent, free_port

    os.makedirs(out_dir, exist_ok=True)
    os.makedirs(cal_dir, exist_ok=True)
    port = free_port()
    launchers: list[CellLauncher] = []
    viewers: list[subprocess.Popen[bytes]] = []
    runs: list[CellRun] = []
    sampler: ProcSampler | None = None
    stop = threading.Event()
    t_start = time.monotonic()
    result: dict[str, Any] = {
        "config": cfg.__dict__ | {"label": label},
        "budget_ms": {"cycle": budget.cycle_ms, "cycle_minus_motion": budget.overhead_ms},
        "ok": False,
    }
    try:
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
            with console.status(f"{label} starting cell {cell} ..."):
                lch.start(timeout_s=120.0)
            runs.append(CellRun(cell, lch.run_dir, os.path.join(cal_dir, f"{cell}.json")))
        endpoint = launchers[0].endpoint
        result["endpoint"] = endpoint

        # Calibrate the cells not calibrated yet, in parallel. The file stays valid for the
        # later configurations of a sweep: the same simulated cell, the head never moves
        # (servo_spot warns if it did).
        todo = [r for r in runs if not os.path.exists(r.cal_path)]
        cal_errors: dict[str, str] = {}

        def cal(r: CellRun) -> None:
            # Twice: a single move halted by a watchdog on a busy machine should not cost
            # the whole configuration (the error of the last attempt is reported).
            for _ in range(2):
                cal_errors[r.cell] = _calibrate(endpoint, r.cell, r.cal_path, r.run_dir)
                if not cal_errors[r.cell]:
                    return

        ths = [threading.Thread(target=cal, args=(r,), daemon=True) for r in todo]
        with console.status(f"{label} calibrating {', '.join(r.cell for r in todo)} ..."):
            for th in ths:
                th.start()
            for th in ths:
                th.join(CAL_TIMEOUT_S + 10.0)
        bad = {c: e for c, e in cal_errors.items() if e}
        if bad:
            raise VservoError(f"calibration failed: {bad}")

        for r in runs:
            out = os.path.join(r.run_dir, "viewers.json")
            if os.path.exists(out):
                os.remove(out)
            if cfg.viewers > 0:
                logf = open(os.path.join(r.run_dir, "viewers.log"), "ab")  # noqa: SIM115
                viewers.append(
                    subprocess.Popen(
                        [
                            sys.executable,
                            "-m",
                            "vservo.lab.bench.load",
                            "--viewer",
                            "--connect",
                            endpoint,
                            "--cell",
                            r.cell,
                            "--k",
                            str(cfg.viewers),
                            "--fps",
                            str(cfg.fps),
                            "--out",
                            out,
                            "--max-s",
                            str(cfg.duration_s + 300.0),
                        ],
                        stdout=logf,
                        stderr=subprocess.STDOUT,
                        stdin=subprocess.DEVNULL,
                        preexec_fn=_die_with_parent,
                    )
                )
                logf.close()

        pids = {"router": launchers[0].procs["router"].pid, "bench": os.getpid()}
        for lch in launchers:
            for name, p in lch.procs.items():
                if name != "router":
                    pids[f"{lch.cell}/{name}"] = p.pid
        for r, v in zip(runs, viewers, strict=False):
            pids[f"{r.cell}/viewers"] = v.pid
        sampler = ProcSampler(
            pids, cfg.sample_s, max_samples=int(cfg.duration_s / cfg.sample_s) + 200
        )
        sampler.start()

        # Image server counters at the start, so the report counts the load window only.
        health0 = {r.cell: _image_health(endpoint, r.cell) for r in runs}
        deadline = time.monotonic() + cfg.duration_s
        loops = [
            threading.Thread(target=r.loop, args=(endpoint, deadline, stop), daemon=True)
            for r in runs
        ]
        for th in loops:
            th.start()
        t_load = time.monotonic()
        with console.status(f"{label} loading for {cfg.duration_s:.0f} s ...") as st:
            while time.monotonic() < deadline:
                time.sleep(min(2.0, max(0.0, deadline - time.monotonic())))
                done = sum(len(r.cycles) for r in runs)
                st.update(
                    f"{label} loading: {time.monotonic() - t_load:.0f}/{cfg.duration_s:.0f} s,"
                    f" {done} servo cycles"
                )
            for th in loops:  # the running jobs finish (bounded by the job time-out)
                th.join(JOB_TIMEOUT_S + 30.0)
        result["load_s"] = time.monotonic() - t_load
        sampler.stop()

        for v in viewers:
            v.send_signal(signal.SIGTERM)
        for v in viewers:
            try:
                v.wait(timeout=15.0)
            except subprocess.TimeoutExpired:
                v.kill()
        cells = []
        for r in runs:
            row = r.summary()
            h1 = _image_health(endpoint, r.cell)
            row["image_server"] = {k: v - health0[r.cell].get(k, 0) for k, v in h1.items()}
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
            cells.append(row)
        result["cells"] = cells
        result["processes"] = sampler.summary()
        result["series"] = sampler.series()
        # CPU used by processes not of this run (other tests, experiments): the machine
        # is shared, and this says how much the figures are disturbed.
        mc = result["series"]["machine_cpu_pct"]
        ours = sum(_nz(p["cpu_mean_pct"]) for p in result["processes"].values())
        result["cpu_pct"] = {
            "ours": ours,
            "machine": float(np.mean(mc)) if mc else math.nan,
            "others": float(np.mean(mc)) - ours if mc else math.nan,
            "capacity": 100.0 * (os.cpu_count() or 1),
        }
        result["ok"] = True
    except (VservoError, TimeoutError, RuntimeError, OSError) as exc:
        result["error"] = f"{type(exc).__name__}: {exc}"
        console.print(f"[red]{label} failed:[/] {result['error']}")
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


def _frames(cell: dict[str, Any]) -> dict[str, float]:
    vs = cell.get("viewers", [])
    rec = sum(v["received"] for v in vs)
    drop = sum(v["dropped"] for v in vs)
    stale = sum(v["stale"] for v in vs)
    p99s = [v["age_ms"]["p99"] for v in vs if math.isfinite(v["age_ms"]["p99"])]
    p50s = [v["age_ms"]["p50"] for v in vs if math.isfinite(v["age_ms"]["p50"])]
    el = float(cell.get("viewers_elapsed_s", math.nan))
    return {
        "received": rec,
        "rx_fps_per_viewer": rec / len(vs) / el if vs and el > 0 else math.nan,
        "dropped": drop,
        "dropped_pct": 100.0 * drop / (rec + drop) if rec + drop else math.nan,
        "stale": stale,
        "stale_pct": 100.0 * stale / rec if rec else math.nan,
        "age_p50_ms": float(np.median(p50s)) if p50s else math.nan,
        "age_p99_ms": max(p99s) if p99s else math.nan,
    }


def verdict(result: dict[str, Any], budget: LoadBudget) -> dict[str, Any]:
    """Per criterion, whether the load holds: every cell ran servo cycles, no job or
    positioning move failed, no process exited, and the worst cell's p99 is in budget.

    ``holds``: the whole cycle within ``budget.cycle_ms``; ``holds_without_motion``: the
    cycle minus its motion within ``budget.overhead_ms`` (where the stage stamps exist).
    """
    no = {"holds": False, "holds_without_motion": False}
    if not result.get("ok"):
        return no | {"why": result.get("error", "did not run")}
    worst = worst_oh = 0.0
    for c in result["cells"]:
        cyc = c["stages_ms"].get("cycle")
        if cyc is None:
            return no | {"why": f"{c['cell']}: no servo cycle measured"}
        worst = max(worst, cyc["p99"])
        oh = c["stages_ms"].get("cycle_minus_motion")
        worst_oh = max(worst_oh, oh["p99"] if oh else math.nan)
    out: dict[str, Any] = {"worst_cycle_p99_ms": worst, "worst_cycle_minus_motion_p99_ms": worst_oh}
    for c in result["cells"]:
        if c["jobs_failed"]:
            return out | no | {"why": f"{c['cell']}: {c['jobs_failed']} job(s) or moves failed"}
        if c["exited"]:
            return out | no | {"why": f"{c['cell']}: process exited: {c['exited']}"}
    holds = worst <= budget.cycle_ms
    holds_oh = math.isfinite(worst_oh) and worst_oh <= budget.overhead_ms
    return out | {
        "holds": holds,
        "holds_without_motion": holds_oh,
        "why": f"cycle p99 {worst:.0f} ms {'<=' if holds else '>'} {budget.cycle_ms:.0f};"
        f" without motion {_f(worst_oh)} ms {'<=' if holds_oh else '>'}"
        f" {budget.overhead_ms:.0f}",
    }


# ------------------------------------------------------------------ output


def _f(v: float, nd: int = 0) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.{nd}f}"


STAGE_ORDER = (
    "capture",
    "image_transport",
    "feature_extraction",
    "features_transport",
    "control_computation",
    "command_transport",
    "arm_acceptance",
    "motion",
    "wait_fresh_frame",
    "perception_to_command",
    "cycle",
    "cycle_minus_motion",
)


def print_result(result: dict[str, Any], soak: bool) -> None:
    cfg = result["config"]
    title = f"N={cfg['cells']} cells, K={cfg['viewers']} viewers, F={cfg['fps']:g} fps"
    if not result.get("ok"):
        console.print(f"[red]{title}: {result.get('error')}[/]")
        return
    t = Table(title=f"{title}: per cell")
    for col in (
        "cell",
        "jobs ok/failed",
        "cycles",
        "cycle p50 ms",
        "cycle p99 ms",
        "frames rx",
        "rx fps/viewer",
        "dropped",
        "stale",
        "age p50/p99 ms",
        "camera overruns",
    ):
        t.add_column(col, justify="right")
    for c in result["cells"]:
        cyc = c["stages_ms"].get("cycle", {})
        fr = _frames(c)
        t.add_row(
            c["cell"],
            f"{c['jobs_ok']}/{c['jobs_failed']}",
            str(cyc.get("n", 0)),
            _f(cyc.get("p50", math.nan)),
            _f(cyc.get("p99", math.nan)),
            str(fr["received"]),
            _f(fr["rx_fps_per_viewer"], 1),
            f"{fr['dropped']} ({_f(fr['dropped_pct'], 1)} %)",
            f"{fr['stale']} ({_f(fr['stale_pct'], 1)} %)",
            f"{_f(fr['age_p50_ms'], 1)}/{_f(fr['age_p99_ms'], 1)}",
            str(c.get("image_server", {}).get("stream_overrun", 0)),
        )
    console.print(t)
    names = [s for s in STAGE_ORDER if any(s in c["stages_ms"] for c in result["cells"])]
    if len(names) > 1:
        st = Table(title="servo cycle stages, p50 / p99 ms")
        st.add_column("stage")
        for c in result["cells"]:
            st.add_column(c["cell"], justify="right")
        for s in names:
            st.add_row(
                s,
                *[
                    f"{_f(c['stages_ms'][s]['p50'], 1)} / {_f(c['stages_ms'][s]['p99'], 1)}"
                    if s in c["stages_ms"]
                    else "-"
                    for c in result["cells"]
                ],
            )
        console.print(st)
    pt = Table(title="processes: CPU (% of one core) and RSS")
    cols = ["process", "cpu mean", "cpu max", "rss start MB", "rss max MB", "rss end MB"]
    if soak:
        cols += ["slope MB/min after warm-up", "slope MB/min 2nd half"]
    for col in cols:
        pt.add_column(col, justify="right")
    for name, p in result["processes"].items():
        row = [
            name,
            _f(p["cpu_mean_pct"]),
            _f(p["cpu_max_pct"]),
            _f(p["rss_start_mb"], 1),
            _f(p["rss_max_mb"], 1),
            _f(p["rss_end_mb"], 1),
        ]
        if soak:
            row.append(_f(p["rss_slope_after_warmup_mb_per_min"], 2))
            row.append(_f(p["rss_slope_second_half_mb_per_min"], 2))
        pt.add_row(*row)
    mc = result["series"]["machine_cpu_pct"]
    ours = sum(_nz(p["cpu_mean_pct"]) for p in result["processes"].values())
    pt.caption = (
        f"sum of these processes' mean CPU {ours:.0f} %;"
        f" whole machine mean {_f(float(np.mean(mc)) if mc else math.nan)} % of"
        f" {100 * (os.cpu_count() or 1)} %"
    )
    console.print(pt)
    v = result["verdict"]
    mark = (
        "[green]holds[/]"
        if v["holds"]
        else "[yellow]holds without the motion only[/]"
        if v["holds_without_motion"]
        else "[red]does not hold[/]"
    )
    console.print(f"{mark}: {v['why']}")


def _nz(v: float) -> float:
    return v if math.isfinite(v) else 0.0


def plot_series(result: dict[str, Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result["series"]
    t = np.array(s["t_s"])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 8), sharex=True)
    for name in s["cpu_pct"]:
        style = "-" if name in ("router", "bench") else ("--" if "load1" in name else "-")
        a1.plot(t, s["cpu_pct"][name], style, lw=1, label=name)
        a2.plot(t, s["rss_mb"][name], style, lw=1, label=name)
    if s["machine_cpu_pct"]:
        a1.plot(t, s["machine_cpu_pct"], "k:", lw=1.5, label="machine (all cores)")
    cfg = result["config"]
    a1.set_title(f"N={cfg['cells']} K={cfg['viewers']} F={cfg['fps']:g} fps")
    a1.set_ylabel("CPU % (one core = 100)")
    a2.set_ylabel("RSS MB")
    a2.set_xlabel("s since load start")
    a1.legend(fontsize=6, ncol=4, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sweep(results: list[dict[str, Any]], budget: LoadBudget, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, key, b, title in (
        (axes[0], "worst_cycle_p99_ms", budget.cycle_ms, "servo cycle"),
        (axes[1], "worst_cycle_minus_motion_p99_ms", budget.overhead_ms, "cycle without motion"),
    ):
        for n in SWEEP_CELLS:
            pts = [
                (r["config"]["fps"], r["verdict"][key])
                for r in results
                if r["config"]["cells"] == n
                and math.isfinite(r.get("verdict", {}).get(key, math.nan))
            ]
            if pts:
                ax.plot(*zip(*pts, strict=True), "o-", label=f"N={n}")
        ax.axhline(b, color="r", ls="--", label=f"paper budget {b:.0f} ms")
        ax.set_xlabel("stereo fps")
        ax.set_ylabel("worst cell's p99 (ms)")
        ax.set_title(title)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _write_json(path: str, doc: Any) -> None:
    with open(path, "w") as fh:
        json.dump(doc, fh, indent=1, default=float)


# ------------------------------------------------------------------ command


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
    if soak and sweep:
        raise typer.BadParameter("--soak and --sweep are separate runs: choose one")
    dur = duration_s if duration_s is not None else (600.0 if soak else 45.0 if sweep else 60.0)
    smp = sample_s if sample_s is not None else (5.0 if soak else 1.0)
    validate(cells, viewers, fps, dur, smp)
    if sweep and not 60 <= time_budget_s <= 86400:
        raise typer.BadParameter(f"--time-budget-s must be in [60, 86400], got {time_budget_s}")
    os.environ.setdefault("MUJOCO_GL", "egl")
    run_dir = os.path.join(runs, time.strftime("%Y%m%d-%H%M%S") + "-bench-load")
    os.makedirs(run_dir, exist_ok=True)
    cal_dir = os.path.join(run_dir, "calibration")
    budget = LoadBudget.paper()
    console.print(
        f"run directory {run_dir}; paper budget at p99: cycle {budget.cycle_ms:.0f} ms,"
        f" cycle without motion {budget.overhead_ms:.0f} ms"
    )
    if sweep:
        run_sweep(viewers, dur, smp, time_budget_s, run_dir, cal_dir, budget)
        return
    cfg = LoadConfig(cells, viewers, fps, dur, smp)
    res = run_config(cfg, run_dir, cal_dir, budget, "soak" if soak else "load")
    res["soak"] = soak
    if soak and res.get("ok"):
        res["soak_verdict"] = soak_verdict(res)
    print_result(res, soak)
    if res.get("ok"):
        plot_series(res, os.path.join(run_dir, "cpu_mem.png"))
    if "soak_verdict" in res:
        sv = res["soak_verdict"]
        console.print(
            ("[green]memory flat[/]" if sv["flat"] else "[red]memory grows[/]")
            + f": largest RSS slope after warm-up {sv['worst_slope_mb_per_min']:.2f} MB/min"
            f" ({sv['worst_process']}), threshold {FLAT_SLOPE_MB_MIN} MB/min"
        )
    _write_json(os.path.join(run_dir, "report.json"), res)
    console.print(f"wrote {run_dir}/report.json and cpu_mem.png")
    if not res.get("ok"):
        raise typer.Exit(1)


def soak_verdict(res: dict[str, Any]) -> dict[str, Any]:
    """Flat when no process's RSS grows faster than FLAT_SLOPE_MB_MIN after the warm-up."""
    # The bench process keeps every cycle and truth state it saw: it is the harness, not
    # the system, and is left out.
    procs = {n: p for n, p in res["processes"].items() if n != "bench"}
    slopes = {n: p["rss_slope_after_warmup_mb_per_min"] for n, p in procs.items()}
    worst = max(slopes, key=lambda n: _nz(slopes[n]))
    return {
        "flat": all(_nz(v) < FLAT_SLOPE_MB_MIN for v in slopes.values()),
        "threshold_mb_per_min": FLAT_SLOPE_MB_MIN,
        "worst_process": worst,
        "worst_slope_mb_per_min": slopes[worst],
        "max_rss_mb": {n: p["rss_max_mb"] for n, p in procs.items()},
    }


def run_sweep(
    viewers: int,
    dur: float,
    smp: float,
    time_budget_s: float,
    run_dir: str,
    cal_dir: str,
    budget: LoadBudget,
) -> None:
    """N in SWEEP_CELLS x F in SWEEP_FPS, cheap first, within ``time_budget_s``.

    Every configuration runs, even above one that fails: the table is the measurement
    (how the times grow with N and F), the verdict only reads it. What would not finish
    within the time budget is skipped and marked so.
    """
    t0 = time.monotonic()
    results: list[dict[str, Any]] = []
    for n in SWEEP_CELLS:
        for f in SWEEP_FPS:
            label = f"[N={n} F={f:g}]"
            cfg = LoadConfig(n, viewers, f, dur, smp)
            # A configuration's wall time: start-up, calibration, load, stop.
            if time.monotonic() - t0 + dur + 40.0 * n > time_budget_s:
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
            res = run_config(cfg, sub, cal_dir, budget, label)
            if res.get("ok"):
                plot_series(res, os.path.join(sub, "cpu_mem.png"))
            v = res["verdict"]
            console.print(f"{label} {v['why']} ({res['wall_s']:.0f} s)")
            results.append(res)
    summary = sweep_summary(results, budget)
    print_sweep(results, summary)
    plot_sweep(results, budget, os.path.join(run_dir, "sweep.png"))
    _write_json(
        os.path.join(run_dir, "report.json"),
        {
            "sweep": True,
            "viewers": viewers,
            "duration_s": dur,
            "budget_ms": {"cycle": budget.cycle_ms, "cycle_minus_motion": budget.overhead_ms},
            "wall_s": time.monotonic() - t0,
            "summary": summary,
            "results": [{k: v for k, v in r.items() if k != "series"} for r in results],
        },
    )
    console.print(f"wrote {run_dir}/report.json and sweep.png")


def _largest(held: list[dict[str, Any]]) -> dict[str, Any] | None:
    if not held:
        return None
    top_n = max(c["cells"] for c in held)
    # The highest load: most frames through the router (N x F), then more cells.
    best = max(held, key=lambda c: (c["cells"] * c["fps"], c["cells"]))
    return {
        "holds": [[c["cells"], c["fps"]] for c in held],
        "largest_cells": top_n,
        "largest_fps_at_largest_cells": max(c["fps"] for c in held if c["cells"] == top_n),
        "largest_fps": max(c["fps"] for c in held),
        "highest_load": {"cells": best["cells"], "fps": best["fps"]},
    }


def sweep_summary(results: list[dict[str, Any]], budget: LoadBudget) -> dict[str, Any]:
    ran = [r for r in results if r.get("ok")]
    return {
        "cycle": _largest([r["config"] for r in ran if r["verdict"]["holds"]]),
        "cycle_without_motion": _largest(
            [r["config"] for r in ran if r["verdict"]["holds_without_motion"]]
        ),
        "budget_ms": {"cycle": budget.cycle_ms, "cycle_minus_motion": budget.overhead_ms},
    }


def print_sweep(results: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    b = summary["budget_ms"]
    t = Table(title="sweep: worst cell's p99 against the paper budget")
    for col in (
        "N",
        "F",
        f"cycle p99 ms (<= {b['cycle']:.0f})",
        f"without motion p99 ms (<= {b['cycle_minus_motion']:.0f})",
        "dropped %",
        "stale %",
        "camera overruns",
        "router cpu %",
        "ours / others cpu %",
        "verdict",
    ):
        t.add_column(col, justify="right")
    for r in results:
        c = r["config"]
        v = r.get("verdict", {})
        drop = stale = router = math.nan
        over = cpu = "-"
        if r.get("ok"):
            fr = [_frames(x) for x in r["cells"]]
            drop = max((x["dropped_pct"] for x in fr), key=_nz, default=math.nan)
            stale = max((x["stale_pct"] for x in fr), key=_nz, default=math.nan)
            over = str(sum(x.get("image_server", {}).get("stream_overrun", 0) for x in r["cells"]))
            router = r["processes"].get("router", {}).get("cpu_mean_pct", math.nan)
            cp = r.get("cpu_pct", {})
            cpu = f"{_f(cp.get('ours', math.nan))} / {_f(cp.get('others', math.nan))}"
        mark = (
            "[green]holds[/]"
            if v.get("holds")
            else "[yellow]holds without motion[/]"
            if v.get("holds_without_motion")
            else "[red]no[/]"
        )
        t.add_row(
            str(c["cells"]),
            f"{c['fps']:g}",
            _f(v.get("worst_cycle_p99_ms", math.nan)),
            _f(v.get("worst_cycle_minus_motion_p99_ms", math.nan)),
            _f(drop, 1),
            _f(stale, 1),
            over,
            _f(router),
            cpu,
            f"{mark} {v.get('why', '')}",
        )
    console.print(t)
    for key, what in (
        ("cycle", "the whole cycle"),
        ("cycle_without_motion", "the cycle without motion"),
    ):
        s = summary[key]
        if s:
            hl = s["highest_load"]
            console.print(
                f"{what}: largest N that holds {s['largest_cells']} (up to F ="
                f" {s['largest_fps_at_largest_cells']:g}); largest F {s['largest_fps']:g};"
                f" highest load N={hl['cells']} at F={hl['fps']:g}"
            )
        else:
            console.print(f"[red]{what}: no configuration holds on this machine[/]")


if __name__ == "__main__":
    if "--viewer" in sys.argv[1:]:
        sys.exit(_viewer_main(sys.argv[1:]))
    sys.exit("usage: python -m vservo.lab.bench.load --viewer ... (or: vservo bench load)")
