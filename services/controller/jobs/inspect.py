"""The ``inspect`` job: grasp an object, show it to the camera, describe its shape, choose
the board's hole that fits it (Sections 6-7), and put the object back.

1. The viewing set-up of the calibration (made first, with the empty hand, when missing).
2. The object taken from the table (:mod:`.grasping`), as the ``grasp`` job does.
3. Carried to the far end of the field of sharp view on the optical axis (the face centre
   on the axis, the fingers orthogonal to it), approached on the finger width to the
   standard view, turned until the fingers stand vertical (:mod:`.viewing`).
4. The view, the hand out of view, the background: the object's region and descriptor
   (features service); its size from the fingers' known width.
5. The board's holes from the board view of the head (:mod:`.board_view`), each described
   the same way; the nearest hole (Euclidean on the AR features plus a log-size term)
   among those the peg fits in; refused, not guessed, below the margin.
6. The object put back where it was taken; the head as it was.

Record: ``inspect.json`` (every cycle, both regions, every hole's distance).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from services.controller.jobs.board_view import look_at_board
from services.controller.jobs.context import JobContext
from services.controller.jobs.grasp import _choose
from services.controller.jobs.grasping import (
    Grasper,
    attempts_summary,
    grasper_for,
)
from services.controller.jobs.params import Params, bool_param, float_param, int_param, str_param
from services.controller.jobs.viewing import Setup, Viewer
from vservo import calib
from vservo.cell import GRASP
from vservo.cell.handling import quat_matrix
from vservo.errors import GraspError, InspectionError, VservoError
from vservo.handling import GraspPlan
from vservo.handling.viewing import (
    face_in_tool,
    face_scale_m_per_px,
    fingers_m_per_px,
    view_pose,
)
from vservo.runtime.client import CommandRejected
from vservo.vision.matching import choose_hole

__all__ = ["HIGH_M", "job_inspect", "put_back_from_high", "set_up_and_grasp",
           "view_and_describe"]

HIGH_M = 0.38
"""Hand-tip height above the table over the objects area on the way to and from the
working space (the board's top is at 0.22 m, the arm driver accepts up to 0.40 m there)."""


def set_up_and_grasp(ctx: JobContext, v: Viewer, g: Grasper, cal_path: str, params: Params,
                     record: dict[str, Any], task: str, retries: int
                     ) -> tuple[Setup, bool, list[dict[str, Any]], GraspPlan]:  # fmt: skip
    """Steps 1-2 (module docstring): the viewing set-up, the board's holes, the object
    taken (GraspError when it is not held). Returns the set-up, whether it was made now,
    the holes and the grasp; each goes into ``record``."""
    setup, made = v.ensure_setup(cal_path, bool_param(params, "renew_setup", False))
    record["setup"] = {**setup.__dict__, "made_now": made}
    v.restore_head()
    g.park()
    # The board first: the hand at the park pose is above the board's view.
    holes = look_at_board(ctx, v)
    record["holes"] = holes
    park = g.park()
    _, regions = g.look(park.done_ns)
    seen = _choose(g, regions, params)
    others = [r for r in regions if r is not seen]
    attempts, plan = g.take_with_retry(seen, others, task, retries)
    record["grasp"] = [a.record() for a in attempts]
    if plan is None:
        s = attempts_summary(attempts)
        raise GraspError(f"the object was not held after {len(attempts)} attempt(s): "
                         f"{s['reason']}")  # fmt: skip
    return setup, made, holes, plan


def put_back_from_high(ctx: JobContext, g: Grasper, plan: GraspPlan, put_back: bool) -> str:
    """Over the place the object was taken from, high, down to the lift height, set down
    (unless not ``put_back``); on a failure let go where it is, hand parked. Returns the
    failure, or ''. A straight joint-space move from the working space down to the table
    would sweep the hand through the board below the working space."""
    c, quat = ctx.client, plan.quat_tip_base.tolist()
    try:
        c.move_to(plan.above(HIGH_M - GRASP.height_m), quat)
        c.move_to(plan.above(GRASP.lift_m), quat)
        return g.put_back(plan) if put_back else ""
    except (CommandRejected, VservoError) as exc:
        g.recover()
        return f"{type(exc).__name__}: {exc}"


def _region_record(r: Any) -> dict[str, Any]:
    return {"centre_px": list(r.centre_px), "area_px": r.area_px,
            "equivalent_diameter_px": round(r.equivalent_diameter_px, 2),
            "features": [round(v, 5) for v in r.features],
            "mean_radius_px": round(r.mean_radius_px, 3), "contour_px": r.contour_px}  # fmt: skip


def job_inspect(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """Grasp, view, describe, match, put back.

    Parameters: ``object`` / ``near_x_mm``, ``near_y_mm`` (as ``grasp``), ``calibration``
    (the stereo calibration, with axes and fields of sharp view), ``overhead``,
    ``retries`` (0..2, default 1), ``min_margin`` (0..1, default 0.05: the second-nearest
    hole's distance minus the nearest's), ``renew_setup`` (default false), ``put_back``
    (default true)."""
    t_start = time.monotonic()
    cal_path = str_param(params, "calibration", ctx.calibration_path or calib.DEFAULT_PATH)
    cal = calib.load(cal_path)
    g = grasper_for(ctx, params)
    min_margin = float_param(params, "min_margin", 0.05, 0.0, 1.0)
    retries = int_param(params, "retries", 1, 0, 2)
    v = Viewer(ctx, cal)
    record: dict[str, Any] = {"calibration": cal_path}
    try:
        setup, made, holes, plan = set_up_and_grasp(ctx, v, g, cal_path, params, record,
                                                    "inspect", retries)  # fmt: skip
        t_held = time.monotonic()
        try:
            out = view_and_describe(ctx, v, plan, setup, record)
            record["peg_radius_mm"] = round(1e3 * out["peg_radius_m"], 2)
            record["peg_extent_mm"] = [round(1e3 * v, 2) for v in out["peg_extent_m"]]
            match = choose_hole(out["peg_features"], out["peg_radius_m"], holes, min_margin,
                                peg_extent_m=out["peg_extent_m"])
            record["match"] = match
            t_end = time.monotonic()  # the inspection phase ends with the chosen hole
            record["inspect_s"] = round(t_end - t_held, 1)
        finally:  # the object goes back to the table whatever happened
            v.restore_head()
            # Back over the place it was taken from, high, before setting it down: a
            # straight joint-space move from the working space down to the table would
            # sweep the hand through the board below the working space.
            # (Not through the park pose: some grasp turns are out of reach there.)
            record["put_back_error"] = put_back_from_high(
                ctx, g, plan, bool_param(params, "put_back", True))
    except (CommandRejected, VservoError) as exc:
        record["error"] = f"{type(exc).__name__}: {exc}"
        path = ctx.write_json("inspect.json", record)
        ctx.status("inspect", 0, [], [], done=True, message=f"failed: {exc}")
        raise InspectionError(f"{exc} (record: {path})") from exc
    path = ctx.write_json("inspect.json", record)
    summary = {
        "hole": match["hole"], "centre_x_mm": round(1e3 * match["centre_plate_m"][0], 1),
        "centre_y_mm": round(1e3 * match["centre_plate_m"][1], 1),
        "distance": match["distance"],
        "margin": match["margin"] if match["margin"] is not None else "sole fit",
        "peg_radius_mm": round(1e3 * out["peg_radius_m"], 2),
        "approach_cycles": len(record["approach"]), "turns": len(record["standardise"]),
        "inspect_s": record["inspect_s"], "elapsed_s": round(time.monotonic() - t_start, 1),
        "setup_made": made, "put_back_error": record["put_back_error"],
    }  # fmt: skip
    ctx.status("inspect", 0, [], [], done=True,
               message=f"hole {match['hole']} (distance {match['distance']:.3f}, margin "
                       f"{summary['margin']})")  # fmt: skip
    return path, summary


def view_and_describe(ctx: JobContext, v: Viewer, plan: Any, setup: Any,
                       record: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    """Carry, approach, standardise, view, background: the peg's features and size."""
    c = ctx.client
    t0 = time.monotonic()
    marks: dict[str, float] = {}
    record["timing_s"] = marks

    def mark(name: str) -> None:
        marks[name] = round(time.monotonic() - t0, 2)

    R_grasp = quat_matrix(plan.quat_tip_base)
    face_tool = face_in_tool(plan.tip_base_m, R_grasp, plan.centre_base_m, GRASP.height_m)
    _, R0 = view_pose(v.axis, face_tool, 0.0, setup.roll_rad)
    near, far = v.offsets(face_tool, R0)
    record["offsets_m"] = {"near": near, "far": far, "standard": setup.offset_m}
    # Straight up first: from the lifted pose over the objects area a joint-space move to
    # the working space could sweep the held object over the board's edge; then to the far
    # end of the field of sharp view, turned as the set-up stood the fingers, zooming in.
    c.move_to(plan.above(HIGH_M - GRASP.height_m), plan.quat_tip_base.tolist())
    mark("up")
    far_tip, far_R = view_pose(v.axis, face_tool, far, setup.roll_rad)
    v.zoom_in_while(v.axis.at(far), lambda: v.move(far_tip, far_R))
    mark("carried")
    t, approach, _ = v.approach(face_tool, setup.roll_rad, setup.q_star_px, far, near, far)
    record["approach"] = [a.__dict__ for a in approach]
    mark("approached")
    roll, turns, done = v.standardise(face_tool, t, setup.roll_rad)
    record["standardise"] = [a.__dict__ for a in turns]
    mark("standardised")
    st = c.arm_state()
    opening = float(st.gripper_width_m)
    view = v.step("view", done, setup.pattern_path, opening)
    if view.fingers is None:
        raise InspectionError("the features service measured no fingers in the view")
    tip, R = view_pose(v.axis, face_tool, t, roll)
    mark("viewed")
    away = v.out_of_view(tip, R)
    bg = v.step("background", away, setup.pattern_path, opening)
    mark("background")
    if bg.region is None:
        raise InspectionError("the features service described no region")
    face = v.axis.at(t)
    # The fingers' scale from their outer edges in the view itself.
    fv = view.fingers
    q_view = GRASP.finger_width_m / fingers_m_per_px(fv.gap_px, fv.finger_width_px, opening,
                                                     GRASP.finger_width_m)  # fmt: skip
    scale = face_scale_m_per_px(v.axis, np.asarray(st.p_tip_base_m), face, q_view,
                                GRASP.finger_width_m)
    record["view"] = {"fingers": {"tip_px": list(view.fingers.tip_px),
                                  "finger_width_px": fv.finger_width_px, "gap_px": fv.gap_px,
                                  "width_from_outer_px": q_view,
                                  "direction_rad": fv.direction_rad},
                      "opening_mm": round(1e3 * opening, 2), "m_per_px": scale,
                      "region": _region_record(bg.region), "notes": bg.notes}  # fmt: skip
    return {"peg_features": list(bg.region.features),
            "peg_radius_m": bg.region.mean_radius_px * scale,
            "peg_extent_m": [v * scale for v in bg.region.extent_px]}

