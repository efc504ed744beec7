"""The viewer process of ``vservo bench load``: K sessions on one cell's stereo stream.

Each session subscribes to the stereo frames at the stream's rate and counts what it
misses (gaps in ``frame_seq``) and what arrives stale (older than one frame period), in
constant memory; on SIGTERM the counts go to ``--out`` as JSON. The bench starts one per
cell (:func:`vservo.lab.bench.load.configrun.viewer_command`)::

    python -m vservo.lab.bench.load.viewer --connect tcp/127.0.0.1:7447 --cell load0 \\
        --k 2 --fps 10 --out runs/.../viewers.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from protocol.bus import Bus, BusConfig
from protocol.keys import CellKeys
from protocol.messages import StereoFrame

__all__ = ["AGE_BINS", "AGE_BIN_MS", "FrameCounter", "hist_percentiles", "main"]

AGE_BIN_MS = 0.5
AGE_BINS = 8000
"""Frame ages go to a fixed histogram (0.5 ms bins up to 4 s, plus overflow) so that a
viewer's own memory stays flat however long the run: it must not fake a leak."""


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
                "age_ms": hist_percentiles(self.hist, (50, 99)) | {"max": self.max_age_ms},
            }


def hist_percentiles(hist: np.ndarray, pcts: Sequence[float]) -> dict[str, float]:
    """``{"p50": ms, ...}`` from an age histogram ``hist`` (shape (AGE_BINS + 1,)), each
    percentile at the centre of its bin; NaN when the histogram is empty."""
    total = int(hist.sum())
    if total == 0:
        return {f"p{p:g}": math.nan for p in pcts}
    cum = np.cumsum(hist)
    return {
        f"p{p:g}": float((np.searchsorted(cum, p / 100.0 * total) + 0.5) * AGE_BIN_MS) for p in pcts
    }


def main(argv: Sequence[str] | None = None) -> int:
    """K viewer sessions on one cell's stereo stream until SIGTERM; stats to ``--out``."""
    ap = argparse.ArgumentParser(prog="python -m vservo.lab.bench.load.viewer")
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


if __name__ == "__main__":
    sys.exit(main())
