"""``vservo experiment inspection``: Section 7's inspection over randomised tables, against
truth.

Per trial (seeded): the pegs at a random graspable layout on the table
(:func:`vservo.lab.table_layout.random_layout`), the lamps at a random level in
[``light_lo``, ``light_hi``]; the controller's ``inspect`` job takes each one in a random
order (asked for by its place, as an operator would point at it), shows its face to the
camera, describes it and chooses a hole. The evaluation side then compares with the world's
truth: **grasped** = the job held it and the true peg rose by at least ``LIFTED_M``;
**correct** = the chosen hole's centre (board frame, as measured) is nearest the true centre
of the peg's own hole (:data:`PEG_HOLES`; an object without a hole is correct when it is
refused). The peer measures (Hu moments, ``cv2.matchShapes``) choose among the same holes
from the same outlines (:mod:`vservo.lab.inspection_views`), for their confusion beside the
AR descriptor's.

Writes ``inspection.json``, ``inspection.md``, ``inspection_confusion.png`` and a Rerun
recording ``inspection.rrd`` (every step's images, outlines and distances).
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

from protocol.messages import BodyPose, SimControl
from sim_robot import names as N
from sim_robot.scene.board import HOLES
from vservo.lab.grasping_exp import LIFTED_M, _bodies, _place
from vservo.lab.inspection_views import (
    InspectionRecording,
    confusion_png,
    peer_choices,
)
from vservo.lab.lab import Lab, lab
from vservo.lab.table_layout import random_layout

__all__ = ["PEG_HOLES", "inspection_markdown", "run_inspection"]

PEG_HOLES: dict[str, str | None] = {
    N.PEG_CYLINDER_SMALL: N.HOLE_CIRCLE_SMALL,
    N.PEG_CYLINDER_LARGE: N.HOLE_CIRCLE_LARGE,
    N.PEG_CUBOID_SQUARE: N.HOLE_SQUARE,
    N.PEG_CUBOID_FLAT: N.HOLE_RECTANGLE,
    N.OBJ_PRISM: N.HOLE_TRIANGLE,
}
"""Each peg's own hole (the board's other holes are distractors for it)."""
REFUSED = "refused"


def true_hole(centre_board_m: Sequence[float]) -> tuple[str, float]:
    """The board's hole nearest a measured centre (board frame) and its distance (m)."""
    c = np.asarray(centre_board_m, float)
    d = {h.name: float(np.linalg.norm(np.array(h.centre_m) - c)) for h in HOLES}
    name = min(d, key=d.__getitem__)
    return name, d[name]


def _evaluate(name: str, reply_ok: bool, message: str, rec: dict[str, Any], rise_m: float,
              put_back_m: float, seconds: float) -> dict[str, Any]:  # fmt: skip
    grasp = rec.get("grasp") or []
    held = bool(grasp and grasp[-1]["ok"])
    match = rec.get("match")
    chosen, off = (true_hole(match["centre_plate_m"]) if match else (REFUSED, 0.0))
    want = PEG_HOLES.get(name) or REFUSED
    peers = {k: (true_hole(v)[0] if v is not None else REFUSED)
             for k, v in peer_choices(rec).items()}  # fmt: skip
    row: dict[str, Any] = {
        "object": name, "job_ok": reply_ok, "message": message[:1500],
        "said_held": held, "rise_mm": round(1e3 * rise_m, 1),
        "grasped": bool(held and rise_m >= LIFTED_M),
        "chosen": chosen, "chosen_off_mm": round(1e3 * off, 1), "want": want,
        "correct": chosen == want and (chosen != REFUSED or "no hole matches" in message
                                       or "larger than the peg" in message),
        "inspect_s": rec.get("inspect_s"),
        "seconds": round(seconds, 1), "put_back_mm": round(1e3 * put_back_m, 2),
        "match": match, "peers": peers,
    }  # fmt: skip
    return row


def _board(lb: Lab) -> BodyPose:
    return next(b for b in lb.truth.latest().bodies if b.name == N.BOARD)


def _reset_board(lb: Lab, home: BodyPose) -> bool:
    """The board back at ``home`` if the arm knocked it (True then): a trial's failure must
    not spoil the next ones. Counted in the result; each one is a defect of the motions."""
    now = _board(lb)
    moved = float(np.linalg.norm(np.subtract(now.p_base_m, home.p_base_m)))
    turned = 1.0 - abs(float(np.dot(now.quat_base, home.quat_base)))
    if moved < 0.001 and turned < 1e-6:
        return False
    lb.scene.put(SimControl(header=lb.bus.header(), place_bodies=[home]))
    time.sleep(1.0)
    return True


def _object(lb: Lab, name: str, place: tuple[float, float], d: str, cal: str, overhead: str
            ) -> dict[str, Any]:  # fmt: skip
    t0 = lb.truth.latest()
    start = _bodies(t0)[name]
    t_job = time.monotonic()
    reply = lb.client.job("inspect", {"calibration": cal, "overhead": overhead,
                                      "near_x_mm": 1e3 * place[0], "near_y_mm": 1e3 * place[1]},
                          run_dir=d, timeout_s=900)  # fmt: skip
    took = time.monotonic() - t_job
    with lb.truth.lock:
        states = [s for s in lb.truth.states if s.header.stamp_ns >= t0.header.stamp_ns]
    rise = max((_bodies(s)[name][2] for s in states), default=start[2]) - start[2]
    end = _bodies(lb.truth.latest())[name]
    rec: dict[str, Any] = {}
    path = os.path.join(d, "inspect.json")
    if os.path.exists(path):
        with open(path) as fh:
            rec = json.load(fh)
    rec["summary"] = dict(reply.summary)
    row = _evaluate(name, reply.ok, reply.message, rec, float(rise),
                    float(np.hypot(*(end[:2] - start[:2]))), took)  # fmt: skip
    row["run_dir"] = d
    return row


def run_inspection(run_dir: str, trials: int, seed: int, connect: str | None, cell: str,
                   light: tuple[float, float] = (0.5, 1.5),
                   objects: Sequence[str] = tuple(PEG_HOLES),
                   console: Console | None = None) -> dict[str, Any]:  # fmt: skip
    """The experiment; results also written to ``run_dir``."""
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {"trials": [], "seed": seed, "light": list(light),
                           "objects": list(objects)}  # fmt: skip
    rrd = InspectionRecording(os.path.join(run_dir, "inspection.rrd"))
    with lab(run_dir, connect, cell, console=console) as lb:
        cal = os.path.join(run_dir, "calibration", "calibration.json")
        overhead = os.path.join(run_dir, "calibration", "overhead_calibration.json")
        steps: list[tuple[str, dict[str, float | int | str | bool]]] = [
            ("calibrate", {"samples": 8, "output": cal}),
            ("calibrate_overhead", {"output": overhead}),
        ]
        for job, params in steps:
            reply = lb.client.job(job, params, run_dir=os.path.dirname(cal), timeout_s=600)
            if not reply.ok:
                raise RuntimeError(f"{job} failed: {reply.message}")
            out[job] = dict(reply.summary)
        home = _board(lb)
        out["board_resets"] = []
        with Progress(console=console, transient=False) as bar:
            task = bar.add_task("inspection trials", total=trials * len(objects))
            for k in range(trials):
                if _reset_board(lb, home):
                    out["board_resets"].append(k)
                layout = random_layout(rng, names=list(objects))
                level = float(rng.uniform(*light))
                lb.scene.put(SimControl(header=lb.bus.header(), light_scale=level))
                _place(lb, layout)
                trial: dict[str, Any] = {"trial": k, "light": round(level, 3), "objects": [],
                                         "layout": {n: [round(v, 4) for v in p]
                                                    for n, p in layout.items()}}  # fmt: skip
                for name in rng.permutation(list(layout)):
                    x, y, _ = layout[str(name)]
                    d = os.path.join(run_dir, f"trial{k:03d}", str(name))
                    row = _object(lb, str(name), (x, y), d, cal, overhead)
                    trial["objects"].append(row)
                    rrd.log_object(k, row)
                    bar.advance(task)
                out["trials"].append(trial)
                _write(run_dir, out)
        lb.scene.put(SimControl(header=lb.bus.header(), light_scale=1.0))
    rrd.close()
    _write(run_dir, out)
    return out


def _write(run_dir: str, out: dict[str, Any]) -> None:
    with open(os.path.join(run_dir, "inspection.json"), "w") as fh:
        json.dump(out, fh, indent=1)
    with open(os.path.join(run_dir, "inspection.md"), "w") as fh:
        fh.write(inspection_markdown(out))
    rows = [o for t in out["trials"] for o in t["objects"]]
    if rows:
        confusion_png(rows, os.path.join(run_dir, "inspection_confusion.png"))


def inspection_markdown(out: dict[str, Any]) -> str:
    """The per-peg table of a (possibly partial) result."""
    rows = [o for t in out["trials"] for o in t["objects"]]
    lines = [
        "# Shape inspection over randomised tables (Section 7)",
        "",
        f"{len(out['trials'])} trials, seed {out['seed']}, light level drawn in "
        f"[{out['light'][0]}, {out['light'][1]}]; per trial every peg at a random graspable "
        "layout, each taken, viewed, described and matched by `inspect`. Grasped = held and "
        f"the true peg rose >= {1e3 * LIFTED_M:.0f} mm; correct = the chosen hole is the "
        "peg's own (measured centre nearest its true centre). Inspection time: from held to "
        "the chosen hole (the job's clock). The board was knocked and put back before "
        f"{len(out.get('board_resets', []))} trial(s).",
        "",
        "| peg | trials | grasped | correct hole | refused | Hu correct | matchShapes "
        "correct | inspection s (median / max) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in [*out["objects"], "all"]:
        sel = rows if name == "all" else [r for r in rows if r["object"] == name]
        if not sel:
            continue
        n = len(sel)
        secs = [r["inspect_s"] for r in sel if r["inspect_s"] is not None]
        pc = {m: sum(r["peers"].get(m) == r["want"] for r in sel) for m in ("hu", "match_shapes")}
        lines.append(
            f"| {name} | {n} | {sum(r['grasped'] for r in sel)} | "
            f"{sum(r['correct'] for r in sel)} ({100 * sum(r['correct'] for r in sel) / n:.0f} %)"
            f" | {sum(r['chosen'] == REFUSED for r in sel)} | {pc['hu']} | {pc['match_shapes']} | "
            + (f"{float(np.median(secs)):.1f} / {max(secs):.1f} |" if secs else "- |")
        )
    bad = [(t["trial"], o) for t in out["trials"] for o in t["objects"] if not o["correct"]]
    if bad:
        lines += ["", "## Not correct", ""]
        lines += [f"- trial {k}, {o['object']}: chose {o['chosen']} (want {o['want']}); "
                  f"{o['message'][:300]}" for k, o in bad]  # fmt: skip
    return "\n".join(lines) + "\n"
