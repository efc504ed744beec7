"""``make demo``: the whole cell on one machine, a scripted job, a report, a clean stop."""

from __future__ import annotations

import json
import os
import platform
import time
from typing import Any

from rich.console import Console
from rich.table import Table

from protocol.bus import Bus, BusConfig
from protocol.keys import CellKeys
from vservo import __version__
from vservo.evaluate import LatencyProbe, TruthHistory, evaluate_samples
from vservo.launcher import CellLauncher


def _fmt(s: dict[str, Any], unit: str) -> str:
    if not s.get("n"):
        return "-"
    return f"median {s['median']:.3f} {unit}, p99 {s['p99']:.3f}, max {s['max']:.3f} (n={s['n']})"


def run_demo(
    runs: str = "runs",
    time_scale: float = 1.0,
    port: int | None = None,
    console: Console | None = None,
) -> int:
    console = console or Console(stderr=True)
    run_dir = os.path.abspath(os.path.join(runs, time.strftime("%Y%m%d-%H%M%S") + "-demo"))
    os.makedirs(run_dir, exist_ok=True)
    t0 = time.time()
    report: dict[str, Any] = {
        "vservo": __version__,
        "started": time.strftime("%FT%T%z"),
        "host": platform.node(),
        "run_dir": run_dir,
    }
    launcher = CellLauncher(run_dir, port=port, time_scale=time_scale)
    code = 1
    try:
        with console.status("starting router, world and services ..."):
            launcher.start()
        report["startup_s"] = round(time.time() - t0, 2)
        console.print(
            f"cell up on {launcher.endpoint} in {report['startup_s']} s;"
            f" processes: {', '.join(launcher.procs)}"
        )
        from vservo.cli import run_job

        with Bus(BusConfig(connect=(launcher.endpoint,)), CellKeys(launcher.cell), "demo") as bus:
            truth = TruthHistory(bus)
            latency = LatencyProbe(bus)
            truth.latest(10.0)
            reply = run_job(bus, "tour", {}, run_dir, total=9)
            report["job"] = {
                "name": "tour",
                "ok": reply.ok,
                "message": reply.message,
                "summary": dict(reply.summary),
            }
            if reply.ok:
                with open(reply.result_path) as fh:
                    samples = json.load(fh)["samples"]
                ev = evaluate_samples(samples, truth)
                report["evaluation"] = ev
            report["latency"] = latency.summary()
        report["process_exits"] = [e.__dict__ for e in launcher.events]
        code = 0 if reply.ok and not launcher.events else 1
    except KeyboardInterrupt:
        console.print("[yellow]interrupted[/]")
        report["interrupted"] = True
        code = 130
    except Exception as exc:  # the report must say what went wrong
        report["error"] = f"{type(exc).__name__}: {exc}"
        console.print(f"[red]demo failed:[/] {exc}")
    finally:
        with console.status("stopping ..."):
            launcher.stop()
        report["duration_s"] = round(time.time() - t0, 2)
        with open(os.path.join(run_dir, "report.json"), "w") as fh:
            json.dump(report, fh, indent=1)
    _print_summary(console, report)
    rrd = os.path.join(run_dir, "recording.rrd")
    console.print(
        f"\nreport: {run_dir}/report.json\nrecording: {rrd}\n"
        f"open it with: [bold]rerun {rrd}[/] (or .venv/bin/rerun {rrd})"
    )
    return code


def _print_summary(console: Console, report: dict[str, Any]) -> None:
    t = Table(title="vservo demo")
    t.add_column("what")
    t.add_column("result")
    job = report.get("job", {})
    t.add_row(
        "tour job",
        f"{'ok' if job.get('ok') else 'FAILED'} {job.get('summary', '')} {job.get('message', '')}",
    )
    ev = report.get("evaluation")
    if ev:
        t.add_row("hand-tip detection error", _fmt(ev["detection_error_px"], "px"))
        t.add_row("detections", f"{ev['detections']}/{ev['expected_detections']}")
        t.add_row("arm positioning error", _fmt(ev["arm_error_mm"], "mm"))
        t.add_row("frames captured after motion", str(ev["frames_after_motion"]))
    lat = report.get("latency")
    if lat:
        t.add_row("capture -> features rx", _fmt(lat["capture_to_features_rx_ms"], "ms"))
        t.add_row("capture -> features done", _fmt(lat["capture_to_features_done_ms"], "ms"))
    if report.get("process_exits"):
        t.add_row("process exits", str(report["process_exits"]))
    if report.get("error"):
        t.add_row("error", report["error"])
    t.add_row("duration", f"{report.get('duration_s')} s")
    console.print(t)
