"""``vservo demo`` (``make demo``): the whole cell on one machine, a scripted job, a report,
a clean stop."""

from __future__ import annotations

import json
import os
import platform
import signal
import time
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from vservo import __version__
from vservo.cli import common
from vservo.cli.common import Runs
from vservo.cli.progress import run_job
from vservo.runtime.rundir import make_run_dir, stamp_iso

__all__ = ["demo", "run_demo"]


def demo(
    time_scale: Annotated[float, typer.Option(help="1 real time, 0 fast")] = 1.0,
    runs: Runs = "runs",
    port: Annotated[int, typer.Option(help="router port (0: pick a free one)")] = 0,
    calibrate: Annotated[
        bool, typer.Option(help="also calibrate (45) and servo to the spot")
    ] = True,
) -> None:
    """Start everything, tour the working space's corners and centre, report, stop."""
    code = run_demo(
        runs=runs, time_scale=time_scale, port=port or None, console=common.console,
        calibrate=calibrate,
    )
    raise typer.Exit(code)


def _fmt(s: dict[str, Any], unit: str) -> str:
    if not s.get("n"):
        return "-"
    return f"median {s['median']:.3f} {unit}, p99 {s['p99']:.3f}, max {s['max']:.3f} (n={s['n']})"


def _interrupt(_sig: int, _frame: object) -> None:
    raise KeyboardInterrupt


def run_demo(
    runs: str = "runs",
    time_scale: float = 1.0,
    port: int | None = None,
    console: Console | None = None,
    calibrate: bool = True,
) -> int:
    """Run the demo; the exit code: 0 all went well, 1 something failed, 130 interrupted."""
    # The lab and the launcher load here, not at import: `vservo --help` stays fast.
    from vservo import calib
    from vservo.lab.calibration_exp import evaluate_calibration, servo_to_spot
    from vservo.lab.lab import Lab
    from vservo.lab.truth import LatencyProbe, evaluate_samples
    from vservo.launch.launcher import CellLauncher

    console = console or Console(stderr=True)
    # Ctrl-C (SIGINT, also when a parent shell had it ignored) and SIGTERM both end the
    # demo through the same clean path: stop every process, write the report.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
    run_dir = make_run_dir(runs, "demo")
    t0 = time.time()
    report: dict[str, Any] = {
        "vservo": __version__,
        "started": stamp_iso(),
        "host": platform.node(),
        "run_dir": run_dir,
    }
    launcher = CellLauncher(
        run_dir,
        port=port,
        time_scale=time_scale,
        service_args={"controller": ["--calibration", os.path.join(run_dir, "calibration.json")]},
    )
    code = 1
    try:
        with console.status("starting router, world and services ..."):
            launcher.start()
        report["startup_s"] = round(time.time() - t0, 2)
        console.print(
            f"cell up on {launcher.endpoint} in {report['startup_s']} s;"
            f" processes: {', '.join(launcher.procs)}"
        )
        lb = Lab(launcher.endpoint, launcher.cell, run_dir)
        try:
            latency = LatencyProbe(lb.bus)
            reply = run_job(lb.bus, "tour", {}, run_dir, total=9)
            report["job"] = {
                "name": "tour",
                "ok": reply.ok,
                "message": reply.message,
                "summary": dict(reply.summary),
            }
            ok = reply.ok
            if reply.ok:
                with open(reply.result_path) as fh:
                    samples = json.load(fh)["samples"]
                report["evaluation"] = evaluate_samples(samples, lb.truth)
            report["latency"] = latency.summary()
            if ok and calibrate:
                cal_path = os.path.join(run_dir, "calibration.json")
                reply = run_job(
                    lb.bus, "calibrate", {"samples": 45, "output": cal_path}, run_dir, total=45
                )
                report["calibration"] = {
                    "ok": reply.ok,
                    "message": reply.message,
                    "summary": dict(reply.summary),
                }
                ok = reply.ok
                if reply.ok:
                    cal = calib.load(cal_path)
                    report["calibration"]["vs_truth"] = evaluate_calibration(cal, lb.truth.latest())
                    with console.status("servoing the hand tip onto the light spot ..."):
                        servo = servo_to_spot(lb, cal_path, s=0.5)
                    servo.pop("cycles", None)
                    report["light_spot_servo"] = servo
                    ok = servo["ok"]
        finally:
            lb.close()
        report["process_exits"] = [e.__dict__ for e in launcher.events]
        code = 0 if ok and not launcher.events else 1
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
    c = report.get("calibration")
    if c:
        t.add_row(
            "calibration (45 samples)",
            f"{'ok' if c['ok'] else 'FAILED'} {c['summary']} {c['message']}",
        )
        for cam, row in c.get("vs_truth", {}).items():
            t.add_row(
                f"  {cam} camera vs truth",
                f"reprojection RMS {row['reprojection_rms_px']:.3f} px; M vs true"
                f" {row['M_vs_true_projection_rms_px']:.3f} px; axis"
                f" {row.get('axis_angle_deg', float('nan')):.3f} deg,"
                f" {row.get('axis_offset_at_centre_mm', float('nan')):.2f} mm",
            )
    sv = report.get("light_spot_servo")
    if sv:
        e = sv["abs_error_mm"]
        t.add_row(
            "light-spot servo (s = 0.5)",
            f"{'converged' if sv['ok'] else 'FAILED'} in {sv['summary'].get('cycles', '-')}"
            f" cycles; |error| ({e[0]:.2f}, {e[1]:.2f}, {e[2]:.2f}) mm {sv['message']}",
        )
    if report.get("process_exits"):
        t.add_row("process exits", str(report["process_exits"]))
    if report.get("error"):
        t.add_row("error", report["error"])
    t.add_row("duration", f"{report.get('duration_s')} s")
    console.print(t)
