"""The ``grasp_all`` job: every object of the table taken one after another, each checked
and put back where it stood, as in the paper's Fig. 6 (Section 6; the motions and checks in
:mod:`services.controller.jobs.grasping`). The record ``grasp_all.json`` lists each object's
attempts with their plans, the jaws' widths and the lift checks.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from services.controller.jobs.context import JobContext
from services.controller.jobs.grasping import attempts_summary, grasper_for
from services.controller.jobs.params import Params, int_param
from vservo.errors import GraspError, ServoError

__all__ = ["job_grasp_all"]

def job_grasp_all(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """Take every object on the table one after another, each put back where it stood.

    Parameters: ``retries`` (0..2, default 1), ``overhead``. Fails (after trying them all)
    when any object was not held; the record says which and why."""
    t0 = time.monotonic()
    g = grasper_for(ctx, params)
    retries = int_param(params, "retries", 1, 0, 2)
    park = g.park()
    _, first = g.look(park.done_ns)
    if not first:
        raise GraspError("no object on the table: the overhead camera sees no region")
    places = [g.table_place(r) for r in first]
    rows: list[dict[str, Any]] = []
    for i, place in enumerate(places):
        park = g.park()
        _, regions = g.look(park.done_ns)
        seen, _ = g.nearest(regions, place)
        if seen is None:
            rows.append({"place_base_m": np.round(place, 4).tolist(), "held": False,
                         "attempts": 0, "reason": "no longer where it was"})  # fmt: skip
            continue
        attempts, plan = g.take_with_retry(seen, [r for r in regions if r is not seen],
                                           "grasp_all", retries)  # fmt: skip
        put_back = g.put_back(plan) if plan is not None else ""
        rows.append({"place_base_m": np.round(place, 4).tolist(), **attempts_summary(attempts),
                     "put_back_error": put_back,
                     "record": [a.record() for a in attempts]})  # fmt: skip
        ctx.status("grasp_all", i, place.tolist(), [float(rows[-1]["held"])],
                   message=f"object {i + 1}/{len(places)}: "
                           f"{'held' if rows[-1]['held'] else rows[-1]['reason']}")  # fmt: skip
    path = ctx.write_json("grasp_all.json", {"objects": rows})
    held = sum(1 for r in rows if r["held"])
    ctx.status("grasp_all", len(rows), [], [], done=True, message=f"{held}/{len(rows)} held")
    if held < len(rows):
        bad = "; ".join(f"{r['place_base_m']}: {r['reason']}" for r in rows if not r["held"])
        raise ServoError(f"{held} of {len(rows)} objects held: {bad} (record: {path})")
    return path, {"objects": len(rows), "held": held,
                  "attempts": sum(int(r["attempts"]) for r in rows),
                  "elapsed_s": round(time.monotonic() - t0, 1)}  # fmt: skip
