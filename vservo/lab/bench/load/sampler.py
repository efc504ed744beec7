"""CPU and memory of the bench's processes over a run, read with psutil in a thread.

:class:`ProcSampler` samples named pids every period; :meth:`~ProcSampler.summary` gives per
process the mean and peak CPU, the RSS at start, end and peak, and its slope (MB per
minute, least squares) over the whole run, after the warm-up and over the second half.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from vservo.lab.bench.load.config import WARMUP_FRACTION, WARMUP_MAX_S

__all__ = ["ProcSampler"]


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
        """Per process name: ``cpu_mean_pct``, ``cpu_max_pct``, ``rss_{start,end,max}_mb``
        and the RSS slopes (``rss_slope[_after_warmup|_second_half]_mb_per_min``)."""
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
        """The raw samples: ``t_s`` (s since start), per name ``cpu_pct`` and ``rss_mb``,
        and ``machine_cpu_pct`` (the whole machine, one core = 100)."""
        return {
            "t_s": self.t,
            "cpu_pct": self.cpu,
            "rss_mb": self.rss,
            "machine_cpu_pct": self.machine_cpu,
        }


def _nanstat(fn: Callable[[np.ndarray], Any], v: np.ndarray) -> float:
    return float(fn(v)) if np.isfinite(v).any() else math.nan


def _slope_per_min(t_s: np.ndarray, v: np.ndarray) -> float:
    return float(np.polyfit(t_s / 60.0, v, 1)[0])
