"""The ``vservo`` command: bring a cell up, look at it, run jobs on it, run the demo."""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.table import Table

from protocol.bus import Bus, BusConfig, RemoteError, RequestTimeout
from protocol.keys import SERVICES, CellKeys, service_from_key
from protocol.messages import Health, Ping
from vservo.cli.progress import run_job
from vservo.runtime.rundir import make_run_dir

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="vservo: distributed visual servoing (after Pauli). Start with `vservo demo`.",
)
console = Console(stderr=True)
STATE_FILE = Path(".vservo/up.json")
T = TypeVar("T")

Connect = Annotated[str, typer.Option(help="router endpoint", envvar="VSERVO_CONNECT")]
CellOpt = Annotated[str, typer.Option(help="cell name (key space)", envvar="VSERVO_CELL")]


def _csv(value: str, cast: Callable[[str], T], flag: str, what: str) -> tuple[T, ...]:
    """A comma-separated option as a tuple, or a clear error naming the flag."""
    try:
        return tuple(cast(v) for v in value.split(","))
    except ValueError:
        raise typer.BadParameter(f"{flag} must be {what}, got {value!r}") from None


def _bus(connect: str, cell: str, sender: str = "cli") -> Bus:
    return Bus(BusConfig.from_env(connect), CellKeys(cell), sender)


@app.command()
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


@app.command()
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


@app.command()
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


def _parse_params(items: list[str]) -> dict[str, float | int | str | bool]:
    out: dict[str, float | int | str | bool] = {}
    for it in items:
        if "=" not in it:
            raise typer.BadParameter(f"parameter {it!r} is not KEY=VALUE")
        k, v = it.split("=", 1)
        val: float | int | str | bool
        try:
            val = int(v)
        except ValueError:
            try:
                val = float(v)
            except ValueError:
                val = {"true": True, "false": False}.get(v.lower(), v)
        out[k] = val
    return out


@app.command()
def run(
    job: Annotated[str, typer.Argument(help="job name: tour, grid")],
    param: Annotated[list[str] | None, typer.Option("--param", "-p", help="KEY=VALUE")] = None,
    connect: Connect = "tcp/127.0.0.1:7447",
    cell: CellOpt = "sim",
    runs: str = "runs",
) -> None:
    """Run a controller job on a running cell."""
    params = _parse_params(param or [])
    run_dir = make_run_dir(runs, job)
    with _bus(connect, cell) as bus:
        try:
            reply = run_job(bus, job, params, run_dir, None)
        except (RemoteError, RequestTimeout) as exc:
            console.print(f"[red]{exc}[/]")
            raise typer.Exit(2) from None
    if not reply.ok:
        console.print(f"[red]job {job} failed:[/] {reply.message}")
        raise typer.Exit(1)
    console.print(f"job {job} done: {reply.summary}; results in {reply.result_path}")


@app.command()
def calibrate(
    samples: Annotated[int, typer.Option(help="8 (corners), 45 or 225 stopping places")] = 45,
    grid: Annotated[str, typer.Option(help="instead of --samples: NX,NY,NZ")] = "",
    output: Annotated[str, typer.Option(help="calibration file (default: the controller's)")] = "",
    sharp_view: Annotated[bool, typer.Option(help="also measure the field of sharp view")] = True,
    connect: Connect = "tcp/127.0.0.1:7447",
    cell: CellOpt = "sim",
    runs: str = "runs",
) -> None:
    """Calibrate by servoing (Sections 4-5): M1, M2, optical axes, fields of sharp view."""
    params: dict[str, float | int | str | bool] = {"sharp_view": sharp_view}
    if grid:
        try:
            nx, ny, nz = (int(v) for v in grid.split(","))
        except ValueError:
            raise typer.BadParameter(f"--grid must be NX,NY,NZ, got {grid!r}") from None
        params.update(nx=nx, ny=ny, nz=nz)
        total = nx * ny * nz
    else:
        if samples not in (8, 45, 225):
            raise typer.BadParameter(f"--samples must be 8, 45 or 225, got {samples}")
        params["samples"] = samples
        total = samples
    if output:
        params["output"] = os.path.abspath(output)
    run_dir = make_run_dir(runs, "calibrate")
    with _bus(connect, cell) as bus:
        try:
            reply = run_job(bus, "calibrate", params, run_dir, total)
        except (RemoteError, RequestTimeout) as exc:
            console.print(f"[red]{exc}[/]")
            raise typer.Exit(2) from None
    if not reply.ok:
        console.print(f"[red]calibration failed:[/] {reply.message}")
        raise typer.Exit(1)
    from vservo import calib

    cal = calib.load(str(reply.summary["path"]))
    t = Table(title=f"calibration {reply.summary['path']}")
    for col in ("camera", "samples used", "RMS px", "max px", "rejected", "axis point (m)",
                "axis direction", "sharp view (mm along the axis)"):
        t.add_column(col)
    for c in cal.cameras:
        ax = c.axis
        sv = c.sharp_view
        t.add_row(c.name, str(c.n_used), f"{c.rms_px:.3f}", f"{c.max_px:.3f}",
                  str(len(c.rejected)),
                  "-" if ax is None else str([round(v, 4) for v in ax.point_base_m]),
                  "-" if ax is None else str([round(v, 4) for v in ax.direction_base]),
                  "-" if sv is None else (
                      f"{'' if sv.near_bounded else '<'}{sv.near_offset_m * 1e3:.0f} .."
                      f" {'' if sv.far_bounded else '>'}{sv.far_offset_m * 1e3:.0f}"))
    Console().print(t)
    console.print(f"{reply.summary['samples']} places in {reply.summary['elapsed_s']} s;"
                  f" saved {reply.summary['path']}; run dir {run_dir}")


@app.command()
def demo(
    time_scale: Annotated[float, typer.Option(help="1 real time, 0 fast")] = 1.0,
    runs: str = "runs",
    port: Annotated[int, typer.Option(help="router port (0: pick a free one)")] = 0,
    calibrate: Annotated[
        bool, typer.Option(help="also calibrate (45) and servo to the spot")
    ] = True,
) -> None:
    """Start everything, tour the working space's corners and centre, report, stop."""
    from vservo.cli.demo import run_demo

    code = run_demo(
        runs=runs, time_scale=time_scale, port=port or None, console=console, calibrate=calibrate
    )
    raise typer.Exit(code)


experiment_app = typer.Typer(no_args_is_help=True, help="Experiments against ground truth.")
app.add_typer(experiment_app, name="experiment")


def _bench_app() -> typer.Typer:
    from vservo.lab.bench import register

    return register()


app.add_typer(_bench_app(), name="bench")


@experiment_app.command("calibration")
def experiment_calibration(
    samples: Annotated[str, typer.Option(help="comma-separated sample counts")] = "8,45,225",
    s: Annotated[float, typer.Option(help="servo factor of the light-spot servo")] = 0.5,
    connect: Annotated[str, typer.Option(help="use a running cell instead of starting one")] = "",
    cell: CellOpt = "sim",
    runs: str = "runs",
) -> None:
    """Calibrate with 8, 45, 225 samples; compare with the true cameras; servo to a spot."""
    from vservo.lab.lab import run_calibration_experiment

    counts = _csv(samples, int, "--samples", "integers like 8,45,225")
    if not counts or any(n not in (8, 45, 225) for n in counts):
        raise typer.BadParameter("--samples: each count must be 8, 45 or 225")
    if not 0 < s <= 2:
        raise typer.BadParameter(f"--s must be in (0, 2], got {s}")
    run_dir = make_run_dir(runs, "experiment-calibration")
    res = run_calibration_experiment(run_dir, counts, connect or None, cell, s, console)
    console.print(f"results: {run_dir}/calibration_experiment.md (.json, .png)")
    ok = all(r.get("calibrate_ok") and r.get("servo", {}).get("ok") for r in res["rows"].values())
    raise typer.Exit(0 if ok else 1)


# ------------------------------------------------------------------ Section 10 (issue 5)

Trials = Annotated[int, typer.Option(help="trials per row (seeded random start places)")]
Seed = Annotated[int, typer.Option(help="seed of the start places")]
Variants = Annotated[
    str, typer.Option(help="controllers: both, paper (P-control) or online (Broyden + adaptive)")
]
Camera = Annotated[
    str, typer.Option(help="stereo cameras: standard (640x480), wide (1280x960) or auto")
]
Noise = Annotated[float, typer.Option(help="image noise sigma, grey levels")]
TimeScale = Annotated[float, typer.Option(help="world time scale (0: as fast as possible)")]
Record = Annotated[bool, typer.Option(help="write a Rerun recording of the run")]
Docs = Annotated[str, typer.Option(help="also copy the markdown and PNG to this directory")]
Samples = Annotated[
    int, typer.Option(help="render samples per pixel (MSAA; 0: point-sampled, pixel-locked)")
]


def _section10(
    name: str,
    rows: list[Any],
    *,
    trials: int,
    seed: int,
    variants: str | tuple[Any, ...],
    camera: str,
    noise_sigma: float,
    time_scale: float,
    record: bool,
    runs: str,
    docs: str,
    render_samples: int = 4,
    title: str = "",
) -> None:
    from vservo.lab import section10 as s10

    if isinstance(variants, str):
        if variants not in s10.VARIANTS:
            raise typer.BadParameter(f"--variants must be one of {', '.join(s10.VARIANTS)}")
        variants = s10.VARIANTS[variants]
    if camera not in ("standard", "wide", "auto"):
        raise typer.BadParameter("--camera must be standard, wide or auto")
    cfg = s10.BenchConfig(
        trials=trials,
        seed=seed,
        variants=variants,
        camera=camera,
        noise_sigma=noise_sigma,
        time_scale=time_scale,
        record=record,
        render_samples=render_samples,
    )
    try:
        s10.preflight(rows, cfg)
    except s10.Section10Error as exc:
        console.print(f"[red]refused before anything moved:[/] {exc}")
        raise typer.Exit(2) from None
    run_dir = make_run_dir(runs, name)
    try:
        title = title or s10.TABLES[name][0] if name in s10.TABLES else title
        res = s10.run_rows(name, rows, cfg, run_dir, console, title=title)
    except s10.Section10Error as exc:
        console.print(f"[red]refused before anything moved:[/] {exc}")
        raise typer.Exit(2) from None
    paths = s10.write_outputs(res, run_dir, docs or None)
    s10.print_table(console, res)
    console.print(f"{name} done in {res['wall_s']} s: " + ", ".join(paths))


@experiment_app.command("table1")
def experiment_table1(
    trials: Trials = 8,
    seed: Seed = 1,
    samples: Annotated[str, typer.Option(help="comma-separated sample counts")] = "225,45,8",
    s: Annotated[float, typer.Option(help="servo factor")] = 0.5,
    cycles: Annotated[int, typer.Option(help="servo cycles per trial (the paper: 11)")] = 11,
    variants: Variants = "both",
    camera: Camera = "standard",
    noise_sigma: Noise = 0.5,
    time_scale: TimeScale = 0.0,
    record: Record = True,
    render_samples: Samples = 4,
    runs: str = "runs",
    docs: Docs = "",
) -> None:
    """Table 1: calibrations with 225, 45, 8 samples; s = 0.5; 11 cycles; final error."""
    from vservo.lab import section10 as s10

    counts = _csv(samples, int, "--samples", "integers like 225,45,8")
    if cycles < 1:
        raise typer.BadParameter(f"--cycles must be at least 1, got {cycles}")
    rows = s10.table1_rows(counts, s=s, cycles=cycles)
    _section10("table1", rows, trials=trials, seed=seed, variants=variants, camera=camera,
               noise_sigma=noise_sigma, time_scale=time_scale, record=record, runs=runs,
               docs=docs, render_samples=render_samples)


@experiment_app.command("table2")
def experiment_table2(
    trials: Trials = 8,
    seed: Seed = 1,
    factors: Annotated[str, typer.Option(help="comma-separated servo factors s")] = "0.5,0.7,1.0",
    samples: Annotated[int, typer.Option(help="calibration samples: 8, 45, 225")] = 45,
    stop_mm: Annotated[float, typer.Option(help="stop: error under this, each coordinate")] = 2.0,
    eta: Annotated[float, typer.Option(help="the controller's own stop, px")] = 0.1,
    eta_mm: Annotated[
        float, typer.Option(help="... or when its Jacobian says less than this is left, mm")
    ] = 0.15,
    max_cycles: Annotated[int, typer.Option(help="cycle limit of a trial")] = 40,
    variants: Variants = "both",
    camera: Camera = "standard",
    noise_sigma: Noise = 0.5,
    time_scale: TimeScale = 0.0,
    record: Record = True,
    render_samples: Samples = 4,
    runs: str = "runs",
    docs: Docs = "",
) -> None:
    """Table 2: s = 0.5, 0.7, 1.0; cycles until < 2 mm; final error; oversteering."""
    from vservo.lab import section10 as s10

    fs = _csv(factors, float, "--factors", "numbers like 0.5,0.7,1.0")
    rows = s10.table2_rows(
        fs, samples=samples, stop_mm=stop_mm, eta=eta, max_cycles=max_cycles, eta_mm=eta_mm
    )
    _section10("table2", rows, trials=trials, seed=seed, variants=variants, camera=camera,
               noise_sigma=noise_sigma, time_scale=time_scale, record=record, runs=runs,
               docs=docs, render_samples=render_samples)


@experiment_app.command("table3")
def experiment_table3(
    trials: Trials = 6,
    seed: Seed = 1,
    s: Annotated[float, typer.Option(help="servo factor")] = 0.5,
    samples: Annotated[int, typer.Option(help="calibration samples: 8, 45, 225")] = 45,
    stop_mm: Annotated[float, typer.Option(help="stop: error under this, each coordinate")] = 4.0,
    eta: Annotated[float, typer.Option(help="the controller's own stop, px")] = 0.1,
    eta_mm: Annotated[
        float, typer.Option(help="... or when its Jacobian says less than this is left, mm")
    ] = 0.15,
    max_cycles: Annotated[int, typer.Option(help="cycle limit of a trial")] = 60,
    variants: Variants = "both",
    camera: Camera = "wide",
    noise_sigma: Noise = 0.5,
    time_scale: TimeScale = 0.0,
    record: Record = True,
    render_samples: Samples = 4,
    runs: str = "runs",
    docs: Docs = "",
) -> None:
    """Table 3: head disturbed after calibration (the paper's six rows); look-and-move."""
    from vservo.lab import section10 as s10

    rows = s10.table3_rows(
        s=s, samples=samples, stop_mm=stop_mm, eta=eta, max_cycles=max_cycles, eta_mm=eta_mm
    )
    _section10("table3", rows, trials=trials, seed=seed, variants=variants, camera=camera,
               noise_sigma=noise_sigma, time_scale=time_scale, record=record, runs=runs,
               docs=docs, render_samples=render_samples)


@experiment_app.command("servo")
def experiment_servo(
    pan_deg: Annotated[float, typer.Option(help="pan change after calibration, deg")] = 0.0,
    tilt_deg: Annotated[float, typer.Option(help="tilt change (> 0 looks down), deg")] = 0.0,
    focal_delta_mm: Annotated[float, typer.Option(help="focal length change, mm")] = 0.0,
    s: Annotated[float, typer.Option(help="servo factor")] = 0.5,
    samples: Annotated[int, typer.Option(help="calibration samples: 8, 45, 225")] = 45,
    trials: Trials = 10,
    seed: Seed = 1,
    eta: Annotated[float, typer.Option(help="the controller's own stop, px")] = 0.1,
    eta_mm: Annotated[
        float, typer.Option(help="... or when its Jacobian says less than this is left, mm")
    ] = 0.15,
    max_cycles: Annotated[int, typer.Option(help="cycle limit of a trial")] = 60,
    fixed_cycles: Annotated[int, typer.Option(help="> 0: exactly this many cycles")] = 0,
    stop_mm: Annotated[float, typer.Option(help="stop: error under this, each coordinate")] = 4.0,
    broyden: Annotated[bool, typer.Option(help="online Jacobian update (Broyden)")] = False,
    adaptive: Annotated[bool, typer.Option(help="adaptive servo factor")] = False,
    adaptive_law: Annotated[
        str, typer.Option(help="approach: 0.9 far from the goal, s near it; visp: inverse")
    ] = "approach",
    camera: Camera = "auto",
    noise_sigma: Noise = 0.5,
    time_scale: TimeScale = 0.0,
    record: Record = True,
    render_samples: Samples = 4,
    runs: str = "runs",
    docs: Docs = "",
) -> None:
    """Any row: disturbance, s, samples, eta, options, trials; e.g. --pan-deg 7 --s 0.6."""
    from vservo.lab import section10 as s10

    d = s10.Disturbance(pan_deg, tilt_deg, focal_delta_mm)
    if adaptive_law not in ("approach", "visp"):
        raise typer.BadParameter("--adaptive-law must be approach or visp")
    variant = s10.Variant("custom", broyden, adaptive, adaptive_law)
    row = s10.Row(
        key=f"{d.label()}, s = {s:g}, {samples} samples",
        samples=samples,
        disturbance=d,
        spec=s10.ServoSpec(
            s=s,
            eta=eta,
            eta_mm=eta_mm,
            max_cycles=max(max_cycles, fixed_cycles),
            fixed_cycles=fixed_cycles,
            stop_mm=None if fixed_cycles else stop_mm,
        ),
    )
    _section10("servo", [row], trials=trials, seed=seed, variants=(variant,), camera=camera,
               noise_sigma=noise_sigma, time_scale=time_scale, record=record, runs=runs,
               docs=docs, render_samples=render_samples, title=f"Servo: {row.key}, {variant.label}")


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":
    sys.exit(app())
