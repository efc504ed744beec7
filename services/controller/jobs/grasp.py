"""The ``grasp`` job: one object taken from the table by what the overhead camera sees
(Section 6; the motions and checks in :mod:`services.controller.jobs.grasping`).

It takes the ``object``-th region, largest first, or the one nearest (``near_x_mm``,
``near_y_mm``) on the table, lifts it, checks it, and puts it back where it was (or, with
``hold``, keeps it lifted for the next job).

The overhead calibration is the file ``calibrate_overhead`` wrote (``overhead``, default
beside the controller's stereo calibration). The record ``grasp.json`` lists every attempt
with its plan, the jaws' width and the lift check.
"""

from __future__ import annotations

import time

import numpy as np

from services.controller.jobs.context import JobContext
from services.controller.jobs.grasping import Grasper, attempts_summary, grasper_for
from services.controller.jobs.params import Params, bool_param, float_param, int_param
from vservo.errors import GraspError
from vservo.handling import SeenRegion

__all__ = ["job_grasp"]


def _choose(g: Grasper, regions: list[SeenRegion], params: Params) -> SeenRegion:
    if not regions:
        raise GraspError("no object on the table: the overhead camera sees no region")
    if "near_x_mm" in params or "near_y_mm" in params:
        want = 1e-3 * np.array([float_param(params, k, 0.0, -2000.0, 2000.0)
                                for k in ("near_x_mm", "near_y_mm")])  # fmt: skip
        best, d = g.nearest(regions, want, within_m=0.05)
        if best is None:
            raise GraspError(f"no object within 50 mm of ({1e3 * want[0]:.0f}, "
                             f"{1e3 * want[1]:.0f}) mm: the nearest is {1e3 * d:.0f} mm "
                             f"away")  # fmt: skip
        return best
    k = int_param(params, "object", 0, 0, 63)
    if k >= len(regions):
        raise GraspError(f"object {k} asked for; the table has {len(regions)} "
                         f"(0..{len(regions) - 1})")  # fmt: skip
    return regions[k]


def job_grasp(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """Take one object, check it is held, put it back (or keep it: ``hold``).

    Parameters: ``object`` (index, largest first; default 0) or ``near_x_mm`` /
    ``near_y_mm`` (the object nearest that table place), ``hold`` (default false),
    ``retries`` (0..2, default 1), ``overhead`` (the overhead calibration file)."""
    t0 = time.monotonic()
    g = grasper_for(ctx, params)
    hold = bool_param(params, "hold", False)
    retries = int_param(params, "retries", 1, 0, 2)
    park = g.park()
    _, regions = g.look(park.done_ns)
    seen = _choose(g, regions, params)
    others = [r for r in regions if r is not seen]
    attempts, plan = g.take_with_retry(seen, others, "grasp", retries)
    put_back = g.put_back(plan) if plan is not None and not hold else ""
    record = {"place_base_m": np.round(g.table_place(seen), 4).tolist(),
              "attempts": [a.record() for a in attempts], "hold": hold,
              "put_back_error": put_back}  # fmt: skip
    path = ctx.write_json("grasp.json", record)
    s = attempts_summary(attempts)
    ctx.status("grasp", len(attempts), [], [], done=True,
               message="held" if s["held"] else f"not held: {s['reason']}")  # fmt: skip
    if plan is None:
        raise GraspError(f"the object at {record['place_base_m']} was not held after "
                         f"{len(attempts)} attempt(s): {s['reason']} (record: {path})")  # fmt: skip
    if put_back:
        raise GraspError(f"held, but not put back: {put_back} (record: {path})")
    return path, s | {"elapsed_s": round(time.monotonic() - t0, 1)}
