"""``vservo up``, ``down``, ``status``: bring a cell up in this directory, stop it, look at it."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from protocol.bus import Bus
from protocol.keys import SERVICES, service_from_key
from protocol.messages import Health, Ping
from vservo.cli.common import CellOpt, Connect, _bus, console
from vservo.runtime.rundir import make_run_dir

__all__ = ["STATE_FILE", "down", "status", "up"]

STATE_FILE = Path(".vservo/up.json")
"""Written by ``up`` (launcher pid, port, cell, run dir), read by ``down``; relative to the
working directory, so each directory has its own cell."""


def up(
    port: Annotated[int, typer.Option(help="router port on 127.0.0.1")] = 7447,
    cell: CellOpt = "sim",
    time_scale: Annotated[float, typer.Option(help="1 real time, 0 as fast as possible")] = 1.0,
    fps: Annotated[float, typer.Option(help="stereo stream rate")] = 10.0,
    runs: Annotated[str, typer.Option(help="where run directories go")] = "runs",
) -> None:
    """Start the cell (router, world, five services, recorder) and stay up until Ctrl-C."""
    from vservo.launch.launcher import CellLauncher

    run_dir = make_run_dir(runs, "up")
    launcher = CellLauncher(run_dir, port=port, cell=cell, time_scale=time_scale, fps=fps)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        with console.status(f"starting cell {cell!r} on tcp/127.0.0.1:{port} ..."):
            launcher.start()
        STATE_FILE.parent.mkdir(exist_ok=True)
        STATE_FILE.write_text(
            json.dumps({"pid": os.getpid(), "port": port, "cell": cell, "run_dir": run_dir})
        )
        console.print(
            f"[green]cell {cell!r} up[/] on tcp/127.0.0.1:{port}; logs and recording"
            f" in {run_dir}. `vservo status` to look, Ctrl-C or `vservo down` to stop."
        )
        launcher.on_exit = lambda ev: console.print(
            f"[red]{ev.name} exited with code {ev.returncode}[/]; see {run_dir}/{ev.name}.log"
        )
        stop.wait()
    finally:
        console.print("stopping ...")
        launcher.stop()
        if STATE_FILE.exists():
            STATE_FILE.unlink()
        console.print(
            f"stopped. Recording: {run_dir}/recording.rrd (open: rerun {run_dir}/recording.rrd)"
        )


def down() -> None:
    """Stop the cell started by `vservo up` in this directory."""
    if not STATE_FILE.exists():
        console.print("no cell is up from this directory (no .vservo/up.json)")
        raise typer.Exit(1)
    st = json.loads(STATE_FILE.read_text())
    try:
        os.kill(st["pid"], signal.SIGTERM)
    except ProcessLookupError:
        console.print(f"launcher pid {st['pid']} is gone; removing the stale state file")
        STATE_FILE.unlink()
        raise typer.Exit(1) from None
    for _ in range(150):
        try:
            os.kill(st["pid"], 0)
        except ProcessLookupError:
            console.print("cell stopped")
            return
        time.sleep(0.1)
    console.print(f"[red]launcher {st['pid']} still running after 15 s[/]")
    raise typer.Exit(1)


def _status(bus: Bus) -> list[dict[str, Any]]:
    """One row a service: the five of the cell, the world, then any other that is alive."""
    keys = bus.keys
    alive = {service_from_key(k) for k in bus.alive(keys.alive_all, 1.0)}
    health = {
        h.service: h
        for h in bus.request_all(keys.health_all, Ping(header=bus.header()), Health, timeout_s=1.0)
    }
    rows = []
    for name in (*SERVICES, "world", *sorted(alive - set(SERVICES) - {"world"})):
        h = health.get(name)
        bad = sum(v for k, v in (h.counters.items() if h else []) if "bad" in k or "error" in k)
        rows.append(
            {
                "service": name,
                "alive": name in alive,
                "pid": h.pid if h else None,
                "version": h.version if h else "",
                "health": h.status if h else "",
                "uptime_s": round(h.uptime_s, 1) if h else None,
                "errors": bad,
                "message": h.message if h else "",
            }
        )
    return rows


def status(
    connect: Connect = "tcp/127.0.0.1:7447",
    cell: CellOpt = "sim",
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """List the cell's services: alive (liveliness token), pid, version, health."""
    with _bus(connect, cell) as bus:
        rows = _status(bus)
    if as_json:
        print(json.dumps(rows, indent=1))
        return
    t = Table(title=f"cell {cell!r} via {connect}")
    for col in ("service", "alive", "pid", "version", "health", "uptime s", "refused", "message"):
        t.add_column(col)
    for r in rows:
        t.add_row(
            r["service"],
            "[green]yes[/]" if r["alive"] else "[red]no[/]",
            str(r["pid"] or "-"),
            r["version"],
            r["health"],
            str(r["uptime_s"] or "-"),
            str(r["errors"]),
            r["message"],
        )
    Console().print(t)
    if not all(r["alive"] for r in rows if r["service"] in SERVICES):
        raise typer.Exit(1)
