"""The arm's side of a grasp (Section 6): look from above, come down, close, check, lift.

Everything the hand does is planned from the overhead image through the overhead
calibration (:mod:`vservo.handling`) and checked by what the cell itself measures: the
jaws' width after closing, the object seen lifted. One failed attempt is followed by a
fresh look and one more (``retries``); an object that cannot be held is put down where it
was taken (when it left the table at all) and the hand goes back to where the overhead
camera sees the whole table.

Motions: from the park pose (the working-space centre, fingers down, clear of the overhead
view) to ``transit_m`` above the object with the hand already turned (both ends high: the
joint-space path between them stays above the objects), down to the approach height, then
slowly to the grasp; the reverse on the way out.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from protocol.messages import CommandReply, OverheadFeatures
from services.controller.jobs.context import JobContext
from services.controller.jobs.params import Params, str_param
from vservo import calib
from vservo.calib.overhead import OverheadCalibration, default_path, load_overhead
from vservo.cell import FINGERS_DOWN_QUAT, GRASP, OBJECTS_AREA, WORKING_SPACE, GraspSpec
from vservo.errors import CalibrationError, GraspError, ServoError, VservoError
from vservo.handling import (
    GraspPlan,
    LiftCheck,
    SeenRegion,
    check_lifted,
    check_width,
    grasp_candidates,
)
from vservo.runtime.client import CommandRejected

__all__ = ["PARK_BASE_M", "SAME_PLACE_M", "Attempt", "Grasper"]

log = logging.getLogger("vservo.controller")

PARK_BASE_M = WORKING_SPACE.centre_base_m
"""Where the hand waits while the overhead camera looks: outside its view."""
TRANSIT_M = 0.22
"""Hand-tip height above the table for moving over the objects."""
DESCENT_SPEED = 0.4
"""Speed scale of the last approach and of the lift."""
SAME_PLACE_M = 0.04
"""A region seen again counts as the same object when it stands this near its place."""
SET_DOWN_EARLY_M = 0.012
"""How far above its goal a setting-down hand may stop (the object on the table)."""


@dataclass
class Attempt:
    """One try at one object, for the job's record."""

    ok: bool = False
    reason: str = ""
    plan: dict[str, Any] = field(default_factory=dict)
    width_mm: float = 0.0
    lift_area_ratio: float = 0.0
    refused: list[str] = field(default_factory=list)
    """Grasp directions the arm driver refused, and why."""

    def record(self) -> dict[str, Any]:
        return {"ok": self.ok, "reason": self.reason, "plan": self.plan,
                "width_mm": round(self.width_mm, 2),
                "lift_area_ratio": round(self.lift_area_ratio, 3), "refused": self.refused}


def _plan_record(p: GraspPlan) -> dict[str, Any]:
    return {"tip_base_m": np.round(p.tip_base_m, 4).tolist(),
            "u_base": np.round(p.u_base, 4).tolist(), "turn_deg": p.turn_deg,
            "width_mm": round(1e3 * p.width_m, 1), "length_mm": round(1e3 * p.length_m, 1),
            "opening_mm": round(1e3 * p.opening_m, 1),
            "overlap_mm": round(1e3 * p.overlap_m, 1)}  # fmt: skip


class Grasper:
    """Takes objects seen by the overhead camera, for one job."""

    def __init__(self, ctx: JobContext, cal: OverheadCalibration,
                 spec: GraspSpec = GRASP) -> None:  # fmt: skip
        self.ctx = ctx
        self.cal = cal
        self.spec = spec
        self.z_table = cal.table_z_base_m

    # ---------------------------------------------------------------- looking

    def park(self) -> CommandReply:
        """The hand at the park pose, fingers down (the overhead camera sees the table)."""
        return self.ctx.client.move_to(PARK_BASE_M, FINGERS_DOWN_QUAT)

    def look(self, not_before_ns: int, marker: bool = False
             ) -> tuple[OverheadFeatures, list[SeenRegion]]:  # fmt: skip
        """The objects in an overhead frame captured after ``not_before_ns`` (and the
        gripper's marker, with ``marker``: the hand is over the table)."""
        kinds = ("objects", "marker") if marker else ("objects",)
        f = self.ctx.client.overhead(not_before_ns, kinds=kinds)
        if f.message:
            raise ServoError(f"overhead segmentation failed: {f.message}")
        return f, [SeenRegion.of(r) for r in f.regions if not r.touches_border]

    def _lift_check(self, seen: SeenRegion, not_before_ns: int,
                    expected_px: np.ndarray | None = None) -> LiftCheck:  # fmt: skip
        """The lift check on a frame after ``not_before_ns``; the marker ball, when seen,
        is taken out of any region it merged with (a purple object beside it)."""
        f, after = self.look(not_before_ns, marker=True)
        m = f.marker
        blobs = [(np.array([m.x_px, m.y_px]), m.area_px)] if m is not None and m.found else []
        return check_lifted(seen, after, expected_px=expected_px, exclude=blobs)

    def table_place(self, seen: SeenRegion) -> np.ndarray:
        """(2,) where a region stands on the table (its centre on the grasp plane)."""
        return self.cal.to_plane(seen.centre_px, self.z_table + self.spec.height_m)

    def nearest(self, regions: list[SeenRegion], place: np.ndarray,
                within_m: float = SAME_PLACE_M) -> tuple[SeenRegion | None, float]:  # fmt: skip
        """The region standing nearest the table place ``place`` (2,) and its distance (m);
        None when none is within ``within_m``."""
        if not regions:
            return None, math.inf
        dist = [float(np.linalg.norm(self.table_place(r) - place)) for r in regions]
        k = int(np.argmin(dist))
        return (regions[k] if dist[k] < within_m else None), dist[k]

    # ---------------------------------------------------------------- taking

    def take(
        self, seen: SeenRegion, others: list[SeenRegion], task: str
    ) -> tuple[Attempt, GraspPlan | None]:
        """One attempt: plan, come down, close, check the width, lift, check the lift.

        On success the object is held ``lift_m`` above its place (the plan returned); on
        failure it is put back down (if it left the table), the jaws open, and the hand back
        at the park pose."""
        a = Attempt()
        try:
            plans = grasp_candidates(seen, others, self.cal, self.spec)
        except GraspError as exc:
            a.reason = str(exc)
            return a, None
        c = self.ctx.client
        plan = None
        for p in plans:
            q = p.quat_tip_base.tolist()
            over = p.above(TRANSIT_M - self.spec.height_m)
            try:
                c.move_to(over, q)
            except CommandRejected as exc:
                a.refused.append(f"fingers at {p.turn_deg:+.0f} deg: {exc}")
                continue
            c.gripper(min(p.opening_m, self.spec.max_opening_m))
            try:  # the way down may be out of reach, or blocked, where the way over was not
                c.move_to(p.above(self.spec.approach_m), q)
                c.move_to(p.tip_base_m, q, speed_scale=DESCENT_SPEED)
            except CommandRejected as exc:
                a.refused.append(f"fingers at {p.turn_deg:+.0f} deg, coming down: {exc}")
                c.stop()
                c.move_to(over, q, speed_scale=DESCENT_SPEED)
                continue
            plan = p
            break
        if plan is None:
            a.reason = "the arm reaches no free grasp: " + "; ".join(a.refused)
            self.park()
            return a, None
        a.plan = _plan_record(plan)
        q = plan.quat_tip_base.tolist()
        closed = c.gripper(0.0)
        width = float(closed.arm.gripper_width_m) if closed.arm else 0.0
        a.width_mm = 1e3 * width
        self.ctx.status(task, 0, plan.tip_base_m.tolist(), [a.width_mm],
                        message=f"jaws closed at {a.width_mm:.1f} mm")  # fmt: skip
        a.reason = check_width(width, plan, self.spec)
        if a.reason:
            self._let_go(plan, lifted=False)
            return a, None
        lift = c.move_to(plan.above(self.spec.lift_m), q, speed_scale=DESCENT_SPEED)
        check = self._lift_check(seen, lift.done_ns)
        if check.area_ratio == 0.0:
            check = self._check_at_nadir(seen, plan)
        a.lift_area_ratio = check.area_ratio
        if not check.lifted:
            a.reason = f"not seen lifted: {check.reason}"
            self._let_go(plan, lifted=True)
            return a, None
        a.ok = True
        return a, plan

    def _check_at_nadir(self, seen: SeenRegion, plan: GraspPlan) -> LiftCheck:
        """The lifted object looked at again above the objects area's centre.

        Off the camera's foot the perspective lays the marker's rod and ball (standing up
        from the palm) over the held object's image when the fingers point away from the
        foot; above it they image onto the palm. The region is then searched where the
        calibration projects the held object, and the hand goes back above its place."""
        c = self.ctx.client
        q = plan.quat_tip_base.tolist()
        z = float(plan.tip_base_m[2]) + self.spec.lift_m
        tip = np.array([*OBJECTS_AREA.centre_base_m, z])
        centre = tip + (plan.centre_base_m - plan.tip_base_m)
        try:
            moved = c.move_to(tip, q)
        except CommandRejected as exc:  # out of reach there: the object is put back down
            return LiftCheck(False, 0.0, f"hidden at its place, and {exc}")
        expected = self.cal.project(centre + [0.0, 0.0, 0.5 * self.spec.height_m])[0]
        check = self._lift_check(seen, moved.done_ns, expected)
        log.info("lift check above the camera's foot: %s (area x %.2f)",
                 "lifted" if check.lifted else check.reason, check.area_ratio)  # fmt: skip
        c.move_to(plan.above(self.spec.lift_m), q)
        return check

    def put_back(self, plan: GraspPlan) -> str:
        """Set the held object down where it was taken; the hand back to the park pose.
        Empty, or why that failed (then the hand let go where it was and went back)."""
        try:
            self._let_go(plan, lifted=True)
        except (CommandRejected, VservoError) as exc:
            self.recover()
            return f"{type(exc).__name__}: {exc}"
        return ""

    def _let_go(self, plan: GraspPlan, lifted: bool) -> None:
        c = self.ctx.client
        q = plan.quat_tip_base.tolist()
        if lifted:
            self._set_down(plan)
        c.gripper(min(plan.opening_m, self.spec.max_opening_m))
        c.move_to(plan.above(self.spec.approach_m), q, speed_scale=DESCENT_SPEED)
        c.move_to(plan.above(TRANSIT_M - self.spec.height_m), q)
        self.park()

    def _set_down(self, plan: GraspPlan) -> None:
        """Down to 2 mm above the grasp height: the object lands, it is not dropped. An
        object that slid in the jaws (a ball held above its equator) meets the table
        earlier and the arm stops short of its goal: a guarded move, taken as landed when
        the hand stands still less than ``SET_DOWN_EARLY_M`` above the goal."""
        c = self.ctx.client
        goal = plan.above(0.002)
        try:
            c.move_to(goal, plan.quat_tip_base.tolist(), speed_scale=DESCENT_SPEED)
        except CommandRejected:
            st = c.arm_state()
            time.sleep(0.1)
            st2 = c.arm_state()
            # "Moving" stays true while the servo pushes towards a goal it cannot reach.
            still = np.linalg.norm(np.subtract(st2.p_tip_base_m, st.p_tip_base_m)) < 2e-4
            early = float(st2.p_tip_base_m[2] - goal[2])
            if not still or not -0.002 < early < SET_DOWN_EARLY_M:
                log.error("set down: stopped %.1f mm above the goal (still: %s)", 1e3 * early,
                          still)  # fmt: skip
                raise
            # The servo would go on pushing towards the goal it cannot reach: halt it there.
            c.stop()
            log.info("set down: the object met the table %.1f mm above the goal", 1e3 * early)

    def recover(self) -> None:
        """After a failed motion: jaws open, the hand straight up to the transit height,
        then to the park pose (an object still held is let go where it is)."""
        c = self.ctx.client
        try:
            st = c.arm_state()
            c.gripper(self.spec.max_opening_m)
            up = np.array(st.p_tip_base_m)
            up[2] = max(up[2], self.z_table + TRANSIT_M)
            c.move_to(up, list(st.quat_tip_base), speed_scale=DESCENT_SPEED)
            self.park()
        except (CommandRejected, VservoError) as exc:
            log.error("recovery after a failed grasp failed too: %s", exc)

    def take_with_retry(self, seen: SeenRegion, others: list[SeenRegion], task: str,
                        retries: int) -> tuple[list[Attempt], GraspPlan | None]:  # fmt: skip
        """:meth:`take`, and after a failure a fresh look (the object may have moved) and
        another try, up to ``retries`` times."""
        attempts: list[Attempt] = []
        place = self.table_place(seen)
        for k in range(retries + 1):
            if k:
                park = self.park()
                _, regions = self.look(park.done_ns)
                again, _ = self.nearest(regions, place)
                if again is None:
                    attempts.append(Attempt(reason="the object is no longer where it was"))
                    break
                seen = again
                others = [r for r in regions if r is not seen]
            t0 = time.monotonic()
            try:
                a, plan = self.take(seen, others, task)
            except (CommandRejected, VservoError) as exc:
                a = Attempt(reason=f"{type(exc).__name__}: {exc}", plan={"failed": True})
                plan = None
                self.recover()
            log.info("%s: attempt %d %s in %.1f s%s", task, k + 1, "held" if a.ok else "failed",
                     time.monotonic() - t0, "" if a.ok else f": {a.reason}")  # fmt: skip
            attempts.append(a)
            if a.ok:
                return attempts, plan
            if not a.plan:  # refused before the hand came down: a new look would not help
                break
        return attempts, None


def grasper_for(ctx: JobContext, params: Params) -> Grasper:
    """The grasper of a job, with the overhead calibration its ``overhead`` parameter names
    (default: beside the controller's stereo calibration)."""
    path = str_param(params, "overhead",
                     default_path(ctx.calibration_path or calib.DEFAULT_PATH))  # fmt: skip
    try:
        cal = load_overhead(path)
    except (OSError, CalibrationError) as exc:
        raise CalibrationError(f"no overhead calibration at {path} ({exc}): run the job "
                               f"calibrate_overhead first (vservo run calibrate_overhead)") from exc
    return Grasper(ctx, cal)


def attempts_summary(attempts: list[Attempt]) -> dict[str, Any]:
    """The job summary of one object's attempts (the last one decides)."""
    last = attempts[-1]
    return {"held": last.ok, "attempts": len(attempts), "width_mm": round(last.width_mm, 1),
            "lift_area_ratio": round(last.lift_area_ratio, 3), "reason": last.reason}  # fmt: skip
