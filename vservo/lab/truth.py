"""Evaluation against ground truth: for experiments, the demo's report and tests only.

Nothing that controls the robot imports this module. It listens to the simulator's
``truth/`` key space and compares what the services measured and did with what really
happened.
"""

from __future__ import annotations

import bisect
import threading
import time
from collections import deque
from typing import Any

import numpy as np

from protocol.bus import Bus
from protocol.messages import Features, TruthState
from vservo.vs import project


class TruthHistory:
    """Keeps the recent ground-truth states, to look one up by stamp."""

    def __init__(self, bus: Bus, maxlen: int = 100_000) -> None:
        self.lock = threading.Lock()
        self.stamps: deque[int] = deque(maxlen=maxlen)
        self.states: deque[TruthState] = deque(maxlen=maxlen)
        self.ready = threading.Event()
        bus.subscribe(bus.keys.truth, TruthState, self._put, depth=256)

    def _put(self, t: TruthState) -> None:
        with self.lock:
            self.stamps.append(t.header.stamp_ns)
            self.states.append(t)
        self.ready.set()

    def latest(self, timeout_s: float = 5.0) -> TruthState:
        if not self.ready.wait(timeout_s):
            raise TimeoutError("no ground truth received: is the simulated world running?")
        with self.lock:
            return self.states[-1]

    def at(self, stamp_ns: int, timeout_s: float = 5.0) -> TruthState:
        """The first state published at or after ``stamp_ns`` (waiting for it: on a loaded
        machine the newest state received may still be older than the instant asked for);
        the nearest one if none arrives in time."""
        self.latest()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if self.stamps and self.stamps[-1] >= stamp_ns:
                    stamps = list(self.stamps)
                    return self.states[bisect.bisect_left(stamps, stamp_ns)]
            time.sleep(0.01)
        with self.lock:
            stamps = list(self.stamps)
            i = bisect.bisect_left(stamps, stamp_ns)
            cand = [j for j in (i - 1, i) if 0 <= j < len(stamps)]
            j = min(cand, key=lambda k: abs(stamps[k] - stamp_ns))
            return self.states[j]


def camera_P(t: TruthState, index: int) -> np.ndarray:
    return np.array(t.cameras[index].P).reshape(3, 4)


class LatencyProbe:
    """Capture-to-features latency of every features message seen (ms)."""

    def __init__(self, bus: Bus) -> None:
        self.lock = threading.Lock()
        self.to_rx_ms: list[float] = []
        self.to_done_ms: list[float] = []
        bus.subscribe(bus.keys.features, Features, self._put, depth=256)

    def _put(self, f: Features) -> None:
        stages = {s.stage: s.stamp_ns for s in f.header.trace}
        if "capture" not in stages:
            return
        with self.lock:
            if "features_rx" in stages:
                self.to_rx_ms.append((stages["features_rx"] - stages["capture"]) * 1e-6)
            if "features" in stages:
                self.to_done_ms.append((stages["features"] - stages["capture"]) * 1e-6)

    def summary(self) -> dict[str, Any]:
        with self.lock:
            return {
                "frames": len(self.to_rx_ms),
                "capture_to_features_rx_ms": stats(self.to_rx_ms),
                "capture_to_features_done_ms": stats(self.to_done_ms),
            }


def stats(values: list[float] | np.ndarray) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"n": 0}
    return {
        "n": int(v.size),
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "p99": float(np.percentile(v, 99)),
        "max": float(v.max()),
        "mean": float(v.mean()),
    }


def evaluate_samples(samples: list[dict[str, Any]], truth: TruthHistory) -> dict[str, Any]:
    """Detection error (px) against the projected true tip, arm error (mm) against the
    commanded place, and the capture-after-motion check, per sample and summarised."""
    det: list[float] = []
    arm: list[float] = []
    rows = []
    after_motion = True
    for s in samples:
        t = truth.at(s["capture_ns"])
        p_true = np.array(t.p_tip_base_m)
        arm_err = float(np.linalg.norm(p_true - np.array(s["p_cmd_base_m"])) * 1e3)
        arm.append(arm_err)
        row: dict[str, Any] = {
            "index": s["index"],
            "arm_error_mm": arm_err,
            "reported_vs_true_mm": float(
                np.linalg.norm(p_true - np.array(s["p_tip_base_m"])) * 1e3
            ),
        }
        for cam, side in enumerate(("left", "right")):
            d = s[side]
            uv = project(camera_P(t, cam), p_true)
            row[f"{side}_true_px"] = uv.tolist()
            if d["found"]:
                e = float(np.hypot(d["x_px"] - uv[0], d["y_px"] - uv[1]))
                det.append(e)
                row[f"{side}_error_px"] = e
            else:
                row[f"{side}_error_px"] = None
        after_motion &= s["capture_ns"] >= s["done_ns"]
        rows.append(row)
    n_found = sum(1 for s in samples for side in ("left", "right") if s[side]["found"])
    return {
        "detection_error_px": stats(det),
        "arm_error_mm": stats(arm),
        "detections": n_found,
        "expected_detections": 2 * len(samples),
        "frames_after_motion": after_motion,
        "per_sample": rows,
    }
