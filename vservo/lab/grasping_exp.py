"""``vservo experiment grasping``: Section 6's grasps over randomised tables, against truth.

Per trial (seeded): the table's objects at a random graspable layout
(:func:`vservo.lab.table_layout.random_layout`) and the lamps at a random level in
[``light_lo``, ``light_hi``]; the controller's ``grasp_all`` job takes each object, checks
it and puts it back. The evaluation side then compares what the job reported with the
world's truth (``truth/`` bodies over the job): an object counts as **grasped** when the
job said held *and* the true object rose by at least ``LIFTED_M``; a job's "held" without
the rise is a false report. Put-back error: the true object's displacement on the table.

Writes ``grasping.json`` and ``grasping.md`` (per shape: trials, grasped, false reports,
attempts, width held, put-back error) in the run directory.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import Progress

from protocol.messages import BodyPose, SimControl, TruthState
from sim_robot.scene.objects import TABLE_OBJECTS
from vservo.lab.lab import Lab, lab
from vservo.lab.table_layout import Layout, random_layout

__all__ = ["LIFTED_M", "grasping_markdown", "run_grasping"]

LIFTED_M = 0.10
"""A true rise of at least this means the object was really held (the job lifts 150 mm)."""
PARK_M = (3.0, 3.0)
"""Where the objects not on this trial's table wait (out of every camera's view), 0.2 m
apart along x."""
_HALF_HEIGHT = {o.name: o.half_height_m for o in TABLE_OBJECTS}


def _place(lb: Lab, layout: Layout) -> None:
    """Put the objects at ``layout``, the others away, and wait until the world shows them."""
    poses = []
    away = [o.name for o in TABLE_OBJECTS if o.name not in layout]
    for i, name in enumerate(away):
        poses.append(BodyPose(name=name, p_base_m=(PARK_M[0] + 0.2 * i, PARK_M[1],
                                                   _HALF_HEIGHT[name] + 0.0005),
                              quat_base=(1.0, 0.0, 0.0, 0.0)))  # fmt: skip
    for name, (x, y, yaw) in layout.items():
        h = 0.5 * np.radians(yaw)
        q = (float(np.cos(h)), 0.0, 0.0, float(np.sin(h)))
        poses.append(BodyPose(name=name, p_base_m=(x, y, _HALF_HEIGHT[name] + 0.0005),
                              quat_base=q))  # fmt: skip
    lb.scene.put(SimControl(header=lb.bus.header(), place_bodies=poses))
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        t = lb.truth.latest()
        at = {b.name: np.array(b.p_base_m) for b in t.bodies}
        if all(np.hypot(at[n][0] - x, at[n][1] - y) < 0.002 for n, (x, y, _) in layout.items()):
            time.sleep(0.5)  # settle on the table
            return
        time.sleep(0.05)
    raise TimeoutError("the world did not place the objects")


def _bodies(t: TruthState) -> dict[str, np.ndarray]:
    return {b.name: np.array(b.p_base_m) for b in t.bodies}


def _trial(lb: Lab, rng: np.random.Generator, overhead: str, light: tuple[float, float],
           k: int, per_table: int) -> dict[str, Any]:  # fmt: skip
    layout = random_layout(rng, pick=per_table)
    level = float(rng.uniform(*light))
    lb.scene.put(SimControl(header=lb.bus.header(), light_scale=level))
    _place(lb, layout)
    t0 = lb.truth.latest()
    start = _bodies(t0)
    d = os.path.join(lb.run_dir, f"trial{k:03d}")
    t_job = time.monotonic()
    reply = lb.client.job("grasp_all", {"overhead": overhead}, run_dir=d, timeout_s=900)
    took = time.monotonic() - t_job
    with lb.truth.lock:
        states = [s for s in lb.truth.states if s.header.stamp_ns >= t0.header.stamp_ns]
    rise = {n: max(_bodies(s)[n][2] for s in states) - start[n][2] for n in layout}
    end = _bodies(lb.truth.latest())
    rows_path = os.path.join(d, "grasp_all.json")
    rows: list[dict[str, Any]] = []
    if os.path.exists(rows_path):
        with open(rows_path) as fh:
            rows = json.load(fh)["objects"]
    objects = []
    for name, (x, y, _) in layout.items():
        row = min(rows, key=lambda r: float(np.hypot(r["place_base_m"][0] - x,
                                                     r["place_base_m"][1] - y)),
                  default=None)  # fmt: skip
        said = bool(row and row["held"])
        objects.append({
            "object": name, "said_held": said, "rise_mm": round(1e3 * float(rise[name]), 1),
            "grasped": bool(said and rise[name] >= LIFTED_M),
            "false_report": bool(said and rise[name] < LIFTED_M),
            "attempts": int(row["attempts"]) if row else 0,
            "width_mm": float(row.get("width_mm", 0.0)) if row else 0.0,
            "reason": row["reason"] if row else "not in the job's record",
            "put_back_mm": round(1e3 * float(np.hypot(end[name][0] - x, end[name][1] - y)), 2),
            "tipped": bool(end[name][2] < start[name][2] - 0.005),
        })  # fmt: skip
    return {"trial": k, "light": round(level, 3), "job_ok": reply.ok,
            "layout": {n: [round(v, 4) for v in p] for n, p in layout.items()},
            "job_message": reply.message[:2000], "seconds": round(took, 1),
            "objects": objects}  # fmt: skip


def run_grasping(run_dir: str, trials: int, seed: int, connect: str | None, cell: str,
                 light: tuple[float, float] = (0.5, 1.5), per_table: int = 5,
                 console: Console | None = None) -> dict[str, Any]:  # fmt: skip
    """The experiment; results also written to ``run_dir``. ``per_table``: objects on each
    trial's table, drawn at random from the seven (all seven leave no room for random
    layouts in which each can be taken from the side)."""
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {"trials": [], "seed": seed, "light": list(light),
                           "per_table": per_table}  # fmt: skip
    with lab(run_dir, connect, cell, console=console) as lb:
        cal_dir = os.path.join(run_dir, "overhead")
        overhead = os.path.join(cal_dir, "overhead_calibration.json")
        reply = lb.client.job("calibrate_overhead", {"output": overhead}, run_dir=cal_dir,
                              timeout_s=300)  # fmt: skip
        if not reply.ok:
            raise RuntimeError(f"overhead calibration failed: {reply.message}")
        out["overhead_calibration"] = dict(reply.summary)
        with Progress(console=console, transient=False) as bar:
            task = bar.add_task("grasping trials", total=trials)
            for k in range(trials):
                out["trials"].append(_trial(lb, rng, overhead, light, k, per_table))
                _write(run_dir, out)
                bar.advance(task)
        lb.scene.put(SimControl(header=lb.bus.header(), light_scale=1.0))
    _write(run_dir, out)
    return out


def _write(run_dir: str, out: dict[str, Any]) -> None:
    with open(os.path.join(run_dir, "grasping.json"), "w") as fh:
        json.dump(out, fh, indent=1)
    with open(os.path.join(run_dir, "grasping.md"), "w") as fh:
        fh.write(grasping_markdown(out))


def _stats(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    ok = [r for r in rows if r["grasped"]]
    back = [r["put_back_mm"] for r in ok]
    return {
        "trials": n, "grasped": len(ok), "rate": len(ok) / n if n else 0.0,
        "false_reports": int(sum(r["false_report"] for r in rows)),
        "attempts": float(np.mean([r["attempts"] for r in rows])) if rows else 0.0,
        "width_mm": float(np.median([r["width_mm"] for r in ok])) if ok else 0.0,
        "put_back_median_mm": float(np.median(back)) if back else 0.0,
        "put_back_max_mm": float(np.max(back)) if back else 0.0,
        "tipped": int(sum(r["tipped"] for r in rows)),
    }  # fmt: skip


def grasping_markdown(out: dict[str, Any]) -> str:
    """The per-shape table of a (possibly partial) result."""
    rows = [o for t in out["trials"] for o in t["objects"]]
    names = [o.name for o in TABLE_OBJECTS]
    secs = [t["seconds"] / max(1, len(t["objects"])) for t in out["trials"]]
    lines = [
        "# Grasping over randomised tables (Section 6)",
        "",
        f"{len(out['trials'])} trials, seed {out['seed']}, light level drawn in "
        f"[{out['light'][0]}, {out['light'][1]}]; {out.get('per_table', 7)} of the seven "
        "objects per table at a random graspable layout, all taken by `grasp_all`; "
        f"{float(np.median(secs)) if secs else 0.0:.1f} s per "
        "object (median). Grasped = the job said held and the true object rose >= "
        f"{1e3 * LIFTED_M:.0f} mm.",
        "",
        "| object | trials | grasped | rate | false reports | attempts | width held (mm) "
        "| put back median / max (mm) | tipped |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in [*names, "all"]:
        sel = rows if name == "all" else [r for r in rows if r["object"] == name]
        if not sel:
            continue
        s = _stats(sel)
        lines.append(
            f"| {name} | {s['trials']} | {s['grasped']} | {100 * s['rate']:.0f} % | "
            f"{s['false_reports']} | {s['attempts']:.2f} | {s['width_mm']:.1f} | "
            f"{s['put_back_median_mm']:.1f} / {s['put_back_max_mm']:.1f} | {s['tipped']} |"
        )
    fails = [(t["trial"], o) for t in out["trials"] for o in t["objects"] if not o["grasped"]]
    if fails:
        lines += ["", "## Not grasped", ""]
        lines += [f"- trial {k}, {o['object']}: {o['reason'][:300]}" for k, o in fails]
    return "\n".join(lines) + "\n"
