"""One cell's part of a load run: calibrate it, then servo in a loop and keep its cycles.

:class:`SpotScene` is the bench's hold on a cell (a client and the light spot);
:class:`CellRun` runs ``servo_spot`` from alternating start places until a deadline and
counts its jobs; :func:`cycles_from_result` reads the per-cycle stage times from a job's
``servo_spot.json``; :func:`calibrate_cell` and :func:`image_health` are the single requests
a configuration makes of each cell before and after the load.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from protocol.bus import Bus, BusConfig, RemoteError, RequestTimeout
from protocol.keys import CellKeys
from protocol.messages import Health, Ping
from vservo.errors import VservoError
from vservo.lab.bench.load.config import CAL_TIMEOUT_S, JOB_TIMEOUT_S, START_OFFSETS_M

__all__ = ["CellRun", "SpotScene", "calibrate_cell", "cycles_from_result", "image_health"]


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
        """Show the light spot at ``p_base_m`` (shape (3,), base frame) or hide it."""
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
    """One cell's servo loop and what it measured (``cycles``: stage times in ms)."""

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
                    self._job(lab, goal, start, job_dir, result)
                except (VservoError, TimeoutError, OSError, ValueError) as exc:
                    self.jobs_failed += 1
                    self._error(f"{type(exc).__name__}: {exc}")
                    stop.wait(1.0)  # a dead peer: do not spin
        finally:
            lab.close()

    def _job(
        self, lab: SpotScene, goal: np.ndarray, start: np.ndarray, job_dir: str, result: str
    ) -> None:
        """One servo task: the hand to ``start``, the spot on ``goal``, ``servo_spot``."""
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

    def _error(self, msg: str) -> None:
        if len(self.errors) < 20:
            self.errors.append(msg)

    def summary(self) -> dict[str, Any]:
        """Jobs ok and failed, the first errors, the median job time and per stage n,
        p50, p99 and max (ms)."""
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


def calibrate_cell(endpoint: str, cell: str, cal_path: str, run_dir: str) -> str:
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


def image_health(endpoint: str, cell: str) -> dict[str, int]:
    """The image server's stream and capture counters ({} when it does not answer)."""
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
