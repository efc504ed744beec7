"""The tables ``vservo bench`` prints: latency by stage, a load run per cell, per stage and
per process, a sweep against the paper budget."""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any

import numpy as np
from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from vservo.cell.latency import StageRow

__all__ = ["print_load_result", "print_rows", "print_sweep"]


def print_rows(rows: list[StageRow], title: str, console: Console | None = None) -> None:
    """Per stage n, p50, p95, p99, max and the verdict against its budget (to stdout by
    default: the table is the command's output)."""
    t = Table(title=title)
    for c in ("stage", "n", "p50 ms", "p95 ms", "p99 ms", "max ms", "budget ms", "verdict"):
        t.add_column(c, justify="right" if c != "stage" else "left")
    for r in rows:
        verdict = "-" if r.within is None else ("[green]within[/]" if r.within else "[red]OVER[/]")
        t.add_row(r.stage, str(r.n), *(f"{v:.1f}" for v in (r.p50, r.p95, r.p99, r.max)),
                  "-" if r.budget_ms is None else f"{r.budget_ms:.0f}", verdict)
    (console or Console()).print(t)


def print_load_result(result: dict[str, Any], soak: bool, console: Console) -> None:
    """One configuration: per cell, per stage, per process, then the verdict."""
    from vservo.lab.bench.load import STAGE_ORDER, fmt, frames, nz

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
        fr = frames(c)
        t.add_row(
            c["cell"],
            f"{c['jobs_ok']}/{c['jobs_failed']}",
            str(cyc.get("n", 0)),
            fmt(cyc.get("p50", math.nan)),
            fmt(cyc.get("p99", math.nan)),
            str(fr["received"]),
            fmt(fr["rx_fps_per_viewer"], 1),
            f"{fr['dropped']} ({fmt(fr['dropped_pct'], 1)} %)",
            f"{fr['stale']} ({fmt(fr['stale_pct'], 1)} %)",
            f"{fmt(fr['age_p50_ms'], 1)}/{fmt(fr['age_p99_ms'], 1)}",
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
                    f"{fmt(c['stages_ms'][s]['p50'], 1)} / {fmt(c['stages_ms'][s]['p99'], 1)}"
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
            fmt(p["cpu_mean_pct"]),
            fmt(p["cpu_max_pct"]),
            fmt(p["rss_start_mb"], 1),
            fmt(p["rss_max_mb"], 1),
            fmt(p["rss_end_mb"], 1),
        ]
        if soak:
            row.append(fmt(p["rss_slope_after_warmup_mb_per_min"], 2))
            row.append(fmt(p["rss_slope_second_half_mb_per_min"], 2))
        pt.add_row(*row)
    mc = result["series"]["machine_cpu_pct"]
    ours = sum(nz(p["cpu_mean_pct"]) for p in result["processes"].values())
    pt.caption = (
        f"sum of these processes' mean CPU {ours:.0f} %;"
        f" whole machine mean {fmt(float(np.mean(mc)) if mc else math.nan)} % of"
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


def print_sweep(results: list[dict[str, Any]], summary: dict[str, Any], console: Console) -> None:
    """Per configuration the worst cell's p99 against the budget, frames, CPU and verdict;
    then per criterion the largest load that holds."""
    from vservo.lab.bench.load import fmt, frames, nz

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
            fr = [frames(x) for x in r["cells"]]
            drop = max((x["dropped_pct"] for x in fr), key=nz, default=math.nan)
            stale = max((x["stale_pct"] for x in fr), key=nz, default=math.nan)
            over = str(sum(x.get("image_server", {}).get("stream_overrun", 0) for x in r["cells"]))
            router = r["processes"].get("router", {}).get("cpu_mean_pct", math.nan)
            cp = r.get("cpu_pct", {})
            cpu = f"{fmt(cp.get('ours', math.nan))} / {fmt(cp.get('others', math.nan))}"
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
            fmt(v.get("worst_cycle_p99_ms", math.nan)),
            fmt(v.get("worst_cycle_minus_motion_p99_ms", math.nan)),
            fmt(drop, 1),
            fmt(stale, 1),
            over,
            fmt(router),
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
