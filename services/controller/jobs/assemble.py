"""The ``assemble`` job: one cylinder grasped, inspected, its hole chosen (Sections 6-7),
then brought over the hole by the stereo servo of Section 8, and put back.

1. The assembly view's calibration (:mod:`.assembly_view`) and the viewing set-up, made
   first with the empty hand when missing.
2. The board's holes described, the object grasped, viewed and matched -- as ``inspect``.
3. The chosen hole must be round (a cuboid's servo, Section 9, is not built yet: refused
   with that reason) and fit the peg.
4. Up, over the working space's centre (the arm out of both images), the head to the
   assembly view, the plate and the hole measured; down over the hole's triangulated
   place to the start height; the servo (:mod:`.assembly_servo`) until the peg's points
   are on Q*.
5. The insertion is not simulated yet (the board's holes are marks): the peg goes back to
   where it was taken, the head as the calibration has it.

Record: ``assemble.json`` (the inspection's record and ``assembly``: plates, goal, cycles,
``aligned_ns``: the instant an experiment evaluates the alignment at).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from services.controller.jobs.assembly_servo import AssemblyServo, AssemblySpec, start_tip
from services.controller.jobs.assembly_view import board_view, ensure_assembly_calibration
from services.controller.jobs.context import JobContext
from services.controller.jobs.grasping import grasper_for
from services.controller.jobs.inspect import (
    HIGH_M,
    put_back_from_high,
    set_up_and_grasp,
    view_and_describe,
)
from services.controller.jobs.params import (
    Params,
    bool_param,
    choice_param,
    float_param,
    int_param,
    str_param,
)
from services.controller.jobs.viewing import Viewer
from vservo import calib
from vservo.cell import GRASP, WORKING_SPACE
from vservo.errors import ServoError, VservoError
from vservo.runtime.client import CommandRejected
from vservo.vision.assembly import TANGENT_RULES
from vservo.vision.matching import choose_hole

__all__ = ["is_round", "job_assemble"]


def is_round(area_m2: float, extent_m: tuple[float, float] | list[float]) -> bool:
    """A region's area over its minimum-area rectangle's is pi / 4 for a circle (1 for a
    rectangle, 1/2 for a triangle, ~0.56 for the cross), its sides equal."""
    e0, e1 = sorted(float(v) for v in extent_m)
    if e1 <= 0.0:
        return False
    return 0.74 <= area_m2 / (e0 * e1) <= 0.83 and e0 / e1 >= 0.93


def job_assemble(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """Grasp, inspect, choose the hole, servo over it, put back.

    Parameters: as ``inspect`` (``object`` / ``near_x_mm``, ``near_y_mm``,
    ``calibration``, ``overhead``, ``retries``, ``min_margin``, ``renew_setup``), and
    ``renew_assembly`` (default false: make the assembly view's calibration again),
    ``hover_mm`` (1..60, default 15), ``s`` (0.1..1.5, default 0.7), ``rule``
    (``centre``, the default, ``vanishing`` or ``parallel``: which point of each
    half-ellipse is servoed, :mod:`vservo.vision.assembly`)."""
    t_start = time.monotonic()
    cal_path = str_param(params, "calibration", ctx.calibration_path or calib.DEFAULT_PATH)
    cal = calib.load(cal_path)
    g = grasper_for(ctx, params)
    min_margin = float_param(params, "min_margin", 0.05, 0.0, 1.0)
    retries = int_param(params, "retries", 1, 0, 2)
    spec = AssemblySpec(hover_m=1e-3 * float_param(params, "hover_mm", 15.0, 1.0, 60.0),
                        s=float_param(params, "s", 0.7, 0.1, 1.5),
                        rule=choice_param(params, "rule", "centre", list(TANGENT_RULES)))
    v = Viewer(ctx, cal)
    record: dict[str, Any] = {"calibration": cal_path}
    c = ctx.client
    try:
        acal, made_a = ensure_assembly_calibration(ctx, cal, cal_path,
                                                   bool_param(params, "renew_assembly", False))
        record["assembly_calibration"] = {"made_now": made_a, "rms_px": [
            acal.cameras[0].rms_px, acal.cameras[1].rms_px], "samples": acal.samples_used}
        setup, _, holes, plan = set_up_and_grasp(ctx, v, g, cal_path, params, record,
                                                 "assemble", retries)  # fmt: skip
        quat = tuple(float(q) for q in plan.quat_tip_base)
        try:
            out = view_and_describe(ctx, v, plan, setup, record)
            match = choose_hole(out["peg_features"], out["peg_radius_m"], holes, min_margin,
                                peg_extent_m=out["peg_extent_m"])  # fmt: skip
            record["match"] = match
            hole = next(h for h in holes if h["index"] == match["hole"])
            if not is_round(hole["area_m2"], hole["extent_m"]):
                raise ServoError(f"the chosen hole {match['hole']} is not round: the assembly "
                                 "of cuboids (Section 9) is not built yet")  # fmt: skip
            v.restore_head()
            c.move_to(plan.above(HIGH_M - GRASP.height_m), quat)
            bottom = np.array([plan.centre_base_m[0], plan.centre_base_m[1],
                               g.cal.table_z_base_m])  # fmt: skip
            bft = bottom - np.asarray(plan.tip_base_m, float)
            servo = AssemblyServo(ctx, acal, tuple(hole["centre_plate_m"]),  # type: ignore[arg-type]
                                  float(hole["mean_radius_m"]), float(out["peg_radius_m"]),
                                  bft, quat, spec, v.images_dir)  # type: ignore[arg-type]
            record["assembly"] = servo.record
            # over the board, high: the arm out of both images (over the objects area its
            # links hid the plate from the left camera) and the peg above their top rows
            c.move_to(WORKING_SPACE.centre_base_m, quat)
            moved = board_view(ctx, cal.head_state())
            centre = servo.look(int(moved.done_ns))
            servo.run(start_tip(centre, bft, spec.start_hover_m, centre[2]))
        finally:  # the peg goes back to the table whatever happened
            v.restore_head()
            try:  # up from over the board first
                tip = np.array(c.arm_state().p_tip_base_m)
                if tip[2] < HIGH_M:
                    c.move_to([tip[0], tip[1], HIGH_M], quat)
            except (CommandRejected, VservoError) as exc:
                record["up_error"] = f"{type(exc).__name__}: {exc}"
            record["put_back_error"] = put_back_from_high(
                ctx, g, plan, bool_param(params, "put_back", True))
    except (CommandRejected, VservoError) as exc:
        record["error"] = f"{type(exc).__name__}: {exc}"
        path = ctx.write_json("assemble.json", record)
        ctx.status("assemble", 0, [], [], done=True, message=f"failed: {exc}")
        raise ServoError(f"{exc} (record: {path})") from exc
    path = ctx.write_json("assemble.json", record)
    a = record["assembly"]
    summary: Params = {
        "hole": match["hole"], "cycles": len(a["cycles"]), "error_px": round(a["error_px"], 3),
        "servo_s": a["servo_s"], "aligned_ns": a["aligned_ns"],
        "peg_radius_mm": round(1e3 * out["peg_radius_m"], 2),
        "hole_radius_mm": round(1e3 * float(hole["mean_radius_m"]), 2),
        "assembly_calibrated_now": made_a, "elapsed_s": round(time.monotonic() - t_start, 1),
        "put_back_error": record["put_back_error"],
    }  # fmt: skip
    ctx.status("assemble", len(a["cycles"]), [], [], done=True,
               message=f"over hole {match['hole']}: |Q* - Q| {a['error_px']:.2f} px after "
                       f"{len(a['cycles'])} cycles")  # fmt: skip
    return path, summary
