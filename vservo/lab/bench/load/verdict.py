"""What a load run's figures say: whether a configuration holds the paper budget, whether a
soak's memory stays flat, which loads of a sweep hold; and the frame counts per cell.

Each function reads the result documents of :func:`~vservo.lab.bench.load.configrun.run_config`
(plain dicts, as written into ``report.json``) and adds nothing to them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vservo.lab.bench.load.config import FLAT_SLOPE_MB_MIN, LoadBudget

__all__ = ["fmt", "frames", "nz", "soak_verdict", "sweep_summary", "verdict"]


def fmt(v: float | None, nd: int = 0) -> str:
    """``v`` with ``nd`` decimals, ``-`` when it is missing or not finite."""
    return "-" if v is None or not math.isfinite(v) else f"{v:.{nd}f}"


def nz(v: float) -> float:
    """``v``, or 0 when it is not finite (for sums and maxima over partial figures)."""
    return v if math.isfinite(v) else 0.0


def frames(cell: dict[str, Any]) -> dict[str, float]:
    """A cell's viewer counts summed over its viewers: frames received, per viewer per
    second, dropped and stale (count and %), frame age p50 (median of the viewers') and
    p99 (the worst viewer's), ms."""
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
        f" without motion {fmt(worst_oh)} ms {'<=' if holds_oh else '>'}"
        f" {budget.overhead_ms:.0f}",
    }


def soak_verdict(res: dict[str, Any]) -> dict[str, Any]:
    """Flat when no process's RSS grows faster than FLAT_SLOPE_MB_MIN after the warm-up."""
    # The bench process keeps every cycle and truth state it saw: it is the harness, not
    # the system, and is left out.
    procs = {n: p for n, p in res["processes"].items() if n != "bench"}
    slopes = {n: p["rss_slope_after_warmup_mb_per_min"] for n, p in procs.items()}
    worst = max(slopes, key=lambda n: nz(slopes[n]))
    return {
        "flat": all(nz(v) < FLAT_SLOPE_MB_MIN for v in slopes.values()),
        "threshold_mb_per_min": FLAT_SLOPE_MB_MIN,
        "worst_process": worst,
        "worst_slope_mb_per_min": slopes[worst],
        "max_rss_mb": {n: p["rss_max_mb"] for n, p in procs.items()},
    }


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
    """Per criterion (``cycle``, ``cycle_without_motion``) the configurations that hold and
    the largest of them, or ``None`` when none holds."""
    ran = [r for r in results if r.get("ok")]
    return {
        "cycle": _largest([r["config"] for r in ran if r["verdict"]["holds"]]),
        "cycle_without_motion": _largest(
            [r["config"] for r in ran if r["verdict"]["holds_without_motion"]]
        ),
        "budget_ms": budget.as_json(),
    }
