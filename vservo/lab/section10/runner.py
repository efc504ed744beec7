"""Running a table on a cell: preflight, start (or join) the cell, calibrate once per
sample count at the nominal head, every row's trials, partial results saved as they come."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict
from typing import Any

import numpy as np
from rich.console import Console

from sim_robot.scene.realism import default_realism, realism_elements
from vservo.lab.lab import Lab
from vservo.lab.section10.config import (
    MIN_START_DISTANCE_M,
    OVERSTEER_COUPLING,
    OVERSTEER_NOISE_MM,
    BenchConfig,
    Row,
    Section10Error,
)
from vservo.lab.section10.goals import goal_box
from vservo.lab.section10.report import cycles_text, save_json, tri_text
from vservo.lab.section10.stats import summarize
from vservo.lab.section10.trials import Bench
from vservo.lab.section10.views import Plan, preflight
from vservo.launch.launcher import CellLauncher
from vservo.runtime.rundir import stamp_iso

__all__ = ["cell_env", "check_cameras", "run_rows"]


def run_rows(
    name: str,
    rows: Sequence[Row],
    cfg: BenchConfig,
    run_dir: str,
    console: Console | None = None,
    title: str = "",
    lab: Lab | None = None,
) -> dict[str, Any]:
    """Validate, start a cell (or use ``lab``'s), calibrate once per sample count at the
    nominal head, run every row's trials (trial i of every row and controller: goal i from
    start place i); everything refusable is refused first."""
    console = console or Console(stderr=True)
    plan = preflight(rows, cfg)
    camera = plan.camera
    box = goal_box(cfg.goal.margin_m)
    os.makedirs(run_dir, exist_ok=True)
    t_start = time.monotonic()
    result: dict[str, Any] = {
        "experiment": name,
        "title": title,
        "started": stamp_iso(),
        "config": {
            **{k: v for k, v in asdict(cfg).items() if k != "variants"},
            "camera": camera,
            "variants": [asdict(v) | {"label": v.label} for v in cfg.variants],
            "goal_base_m": None if cfg.goal.random else cfg.goal.fixed_m().tolist(),
            "goal_label": cfg.goal.label(),
            "goal_box_base_m": [box.lo.tolist(), box.hi.tolist()],
            "min_start_distance_mm": MIN_START_DISTANCE_M * 1e3,
            "oversteer_noise_mm": OVERSTEER_NOISE_MM,
            "oversteer_coupling": OVERSTEER_COUPLING,
            "start_draws_refused_for_view": plan.refused_starts,
            "goal_draws_refused_for_view": plan.refused_goals,
            # The cells' realism: the cells launched here inherit this $VSERVO_REALISM (a
            # caller's own cell, ``lab``, is the caller's to state).
            "realism": list(realism_elements(default_realism())),
        },
        "geometry": {k: v.summary() for k, v in plan.views.items()},
        "goals_base_m": plan.goals.tolist(),
        "start_places_base_m": plan.starts.tolist(),
        "rows": [],
    }
    if lab is not None:
        _run_on(lab, name, rows, cfg, camera, plan, result, run_dir, console)
    else:
        with experiment_cell(run_dir, camera, cfg, console) as lb:
            _run_on(lb, name, rows, cfg, camera, plan, result, run_dir, console)
    result["finished"] = stamp_iso()
    result["wall_s"] = round(time.monotonic() - t_start, 1)
    save_json(result, run_dir, name)
    return result


@contextmanager
def experiment_cell(run_dir: str, camera: str, cfg: Any, console: Console) -> Iterator[Lab]:
    """A cell started for an experiment (logs and recording in ``run_dir``), and a Lab on
    it; stopped on leaving. ``cfg`` gives ``time_scale``, ``record``, ``render_samples`` and
    ``noise_sigma`` (a :class:`BenchConfig` or the envelope's config)."""
    launcher = CellLauncher(
        run_dir,
        time_scale=cfg.time_scale,
        fps=0.0,  # no stream: every frame used is captured on request
        record=cfg.record,
        extra_env=cell_env(camera, cfg.render_samples),
        service_args={"image_server": ["--noise-sigma", str(cfg.noise_sigma)]},
    )
    with console.status(f"starting the cell ({camera} cameras) ..."):
        launcher.start()
    lb = Lab(launcher.endpoint, launcher.cell, run_dir)
    try:
        yield lb
    finally:
        lb.close()
        launcher.stop()


def check_cameras(lb: Lab, camera: str) -> None:
    """Refuse a cell whose cameras are not the ``camera`` profile's (before anything moves)."""
    from sim_robot.scene import camera_profile

    spec = camera_profile(camera)
    # The first frame of a fresh cell (shaders, buffers, a wide render on a loaded host)
    # can take several seconds: be patient once.
    frame = lb.client.capture(timeout_s=20.0)
    if (frame.left.width, frame.left.height) != (spec.width_px, spec.height_px):
        raise Section10Error(
            f"the cell's cameras give {frame.left.width} x {frame.left.height} images, the "
            f"{camera!r} profile {spec.width_px} x {spec.height_px}: start the cell with "
            f"VSERVO_CAMERA={camera}"
        )


def cell_env(camera: str, render_samples: int) -> dict[str, str]:
    """The environment that gives a launched cell these cameras and this anti-aliasing."""
    return {"VSERVO_CAMERA": camera, "VSERVO_RENDER_SAMPLES": str(render_samples)}


def _run_on(
    lb: Lab,
    name: str,
    rows: Sequence[Row],
    cfg: BenchConfig,
    camera: str,
    plan: Plan,
    result: dict[str, Any],
    run_dir: str,
    console: Console,
) -> None:
    check_cameras(lb, camera)
    bench = Bench(lb, run_dir, console)
    result["nominal_head"] = {k: getattr(bench.head0, k) for k in bench.head0.__struct_fields__}
    for n in sorted({r.samples for r in rows}, reverse=True):
        bench.calibrate(n)
    result["calibrations"] = {str(k): v for k, v in bench.calibrations.items()}
    for ri, row in enumerate(rows):
        result["rows"].append(_run_row(bench, ri, row, cfg, plan.goals, plan.starts, console))
        save_json(result, run_dir, name)  # partial results survive an interruption


def _run_row(
    bench: Bench,
    ri: int,
    row: Row,
    cfg: BenchConfig,
    goals: np.ndarray,
    starts: np.ndarray,
    console: Console,
) -> dict[str, Any]:
    cal = bench.calibrations[row.samples]["path"]
    t0 = time.monotonic()
    head = bench.disturb(row.disturbance) if not row.disturbance.none else bench.head0
    bench.show_goal(goals[0])
    out: dict[str, Any] = {
        "key": row.key,
        "samples": row.samples,
        "disturbance": asdict(row.disturbance),
        "spec": asdict(row.spec),
        "paper": row.paper,
        "head": {k: getattr(head, k) for k in head.__struct_fields__},
        "variants": {},
    }
    try:
        if cfg.look_and_move:
            out["look_and_move"] = bench.look_and_move(
                cal, starts[0], f"r{ri}-look_and_move", goals[0]
            )
        for v in cfg.variants:
            trials = []
            for i, (g, p) in enumerate(zip(goals, starts, strict=True)):
                tr = bench.trial(cal, row.spec, v, p, f"r{ri}-{v.name}-{i:03d}", g)
                trials.append(tr)
                console.print(
                    f"  {row.key} [{v.name}] trial {i}: {_trial_text(tr, not cfg.goal.centre)}"
                )
            out["variants"][v.name] = {
                "label": v.label,
                "summary": summarize(trials),
                "trials": trials,
            }
    finally:
        if not row.disturbance.none:
            bench.restore()
    out["wall_s"] = round(time.monotonic() - t0, 1)
    console.print(_row_text(out))
    return out


def _trial_text(t: dict[str, Any], with_goal: bool = False) -> str:
    """The stop's cycles and error; ``with_goal``: also the goal and the controller's end."""
    goal = ""
    if with_goal:
        goal = "goal (" + ", ".join(f"{v:.3f}" for v in t["goal_base_m"]) + ") m: "
    if not t["success"]:
        return f"{goal}[red]failed[/]: {t['cause'][:160]}"
    e = t["stop_error_mm"]
    txt = f"{goal}{t['stop_cycle']} cycles, ({abs(e[0]):.2f}, {abs(e[1]):.2f}, {abs(e[2]):.2f}) mm"
    if with_goal and t["end_error_mm"] is not None:
        f = t["end_error_mm"]
        txt += f"; end {t['end_cycle']}: ({abs(f[0]):.2f}, {abs(f[1]):.2f}, {abs(f[2]):.2f}) mm"
    return txt + f" [{t['wall_s']:.1f} s]"


def _row_text(r: dict[str, Any]) -> str:
    parts = [f"[bold]{r['key']}[/]"]
    for name, v in r["variants"].items():
        s = v["summary"]
        parts.append(
            f"{name}: {s['successes']}/{s['trials']} ok, cycles {cycles_text(s['cycles'])}, "
            f"error median {tri_text(s['error_mm'], 'median')} max {tri_text(s['error_mm'], 'max')}"
        )
    return " | ".join(parts)
