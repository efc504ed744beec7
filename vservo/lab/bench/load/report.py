"""What a load run leaves in its run directory: ``report.json``, ``cpu_mem.png`` per
configuration (CPU and RSS of every process over the load) and ``sweep.png`` (the worst
cell's p99 against the paper budget, by N and F)."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from vservo.lab.bench.load.config import SWEEP_CELLS, LoadBudget

__all__ = ["STAGE_ORDER", "plot_series", "plot_sweep", "sweep_report", "write_json"]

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
"""The servo cycle's stages in the order of a cycle, then the totals (for tables)."""


def write_json(path: str, doc: Any) -> None:
    """``doc`` as indented JSON (numpy scalars as floats)."""
    with open(path, "w") as fh:
        json.dump(doc, fh, indent=1, default=float)


def sweep_report(
    results: list[dict[str, Any]],
    summary: dict[str, Any],
    viewers: int,
    duration_s: float,
    budget: LoadBudget,
    wall_s: float,
) -> dict[str, Any]:
    """The ``report.json`` of a sweep: every configuration's result without its series."""
    return {
        "sweep": True,
        "viewers": viewers,
        "duration_s": duration_s,
        "budget_ms": budget.as_json(),
        "wall_s": wall_s,
        "summary": summary,
        "results": [{k: v for k, v in r.items() if k != "series"} for r in results],
    }


def plot_series(result: dict[str, Any], path: str) -> None:
    """CPU and RSS of every process over one configuration's load, to a PNG."""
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
    """The worst cell's p99 per N over F, beside the budget, for both criteria, to a PNG."""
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
