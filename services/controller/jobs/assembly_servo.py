"""The stereo assembly servo of a held cylinder over its hole (Section 8), on the bus.

With the head at the assembly view and its calibration (:mod:`.assembly_view`):

1. *Board.* The plate in both images (``plate``), while the hand is away: the controller
   keeps it (the head and the board stay). The hole's centre on the plate and its radius
   (Section 7's board description) give its place: the centre's image in each image
   through the plate's homography, triangulated -- where the peg is first brought.
2. *Goal.* The hole's tangent points (``hole``), triangulated (they correspond, Fig.
   10(b)), raised by the hover height and moved in by the clearance: Q*
   (:func:`vservo.handling.assembly.assembly_goal`).
3. *Cycles.* The peg's bottom face predicted from the arm's reported tip and the grasp's
   offset, measured in both images (``peg``): Q(t); C = s J^+ (Q* - Q) with eq. (11) at
   the peg's tangent point triangulated; the hand moved by C; until ||Q* - Q|| <= eta.
   A cycle whose measurement fails is retried once from the same place; two in a row end
   the servo with the cause.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from protocol.messages import AssemblyReply, PlateSeen
from services.controller.jobs.context import JobContext
from vservo import calib
from vservo.cell.board import BOARD_PLATE_SIZE_M
from vservo.errors import ServoError
from vservo.handling.assembly import assembly_goal, board_normal, bottom_circle, control_step
from vservo.vision.assembly import plate_lines
from vservo.vs import project, stacked_jacobian
from vservo.vs.lines import triangulate

__all__ = ["AssemblyServo", "AssemblySpec"]

log = logging.getLogger("vservo.controller")


@dataclass(frozen=True)
class AssemblySpec:
    """The servo's settings (chosen where the paper is silent)."""

    hover_m: float = 0.015
    """The peg's bottom face above the plate at the goal: its silhouette then stands clear
    of the hole's rim in both images (at 12 mm they touch at the far side)."""
    start_hover_m: float = 0.06
    """Where the peg is first brought over the hole's estimated place."""
    s: float = 0.7
    max_step_m: float = 0.02
    eta_px: float = 0.25
    """||Q* - Q|| over the four coordinates: ~0.1 px a coordinate, ~0.2 mm."""
    max_cycles: int = 15
    rule: str = "centre"
    """The point of each half-ellipse servoed (``vservo.vision.assembly``): the ellipses'
    centres, where a peg tilted in the jaws leaves the tangent points beside each other."""
    stall_px: float = 1.0
    stall_cycles: int = 3
    """Below ``stall_px``, an error no smaller than the best of the last ``stall_cycles``
    ends the servo as converged at the measurement's noise: the four coordinates are not
    all met by a hand position (the features' biases, the calibration's), and the depth
    along the lines of sight, which only the cameras' disparity gives, wanders by 0.5 mm
    a cycle with 0.1 px of noise (measured live: 0.3-0.46 px for 10 cycles)."""
    jump_px: float = 6.0
    """A measurement this far (in any coordinate) from the prediction is checked again: on
    the live cell the hole's rim was once taken for the peg's silhouette, 21 px off."""


@dataclass
class AssemblyServo:
    """One peg over one hole (module docstring)."""

    ctx: JobContext
    acal: calib.Calibration
    hole_centre_plate_m: tuple[float, float]
    hole_radius_m: float
    peg_radius_m: float
    bottom_from_tip_m: np.ndarray
    """(3,) the peg's bottom face centre from the hand tip (the grasp's, base frame)."""
    quat_tip_base: tuple[float, float, float, float]
    spec: AssemblySpec = field(default_factory=AssemblySpec)
    images_dir: str = ""
    record: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.Ms = [self.acal.M1, self.acal.M2]
        self.plates: list[PlateSeen] = []

    def _ask(self, action: str, not_before_ns: int, **kw: Any) -> AssemblyReply:
        r = self.ctx.client.assembly(action, not_before_ns, plates=self.plates,
                                     rule=self.spec.rule, record_dir=self.images_dir,
                                     **kw)  # fmt: skip
        if not r.ok:
            raise ServoError(f"assembly '{action}' measurement refused: {r.message}")
        return r

    def look(self, not_before_ns: int) -> np.ndarray:
        """The plate and the hole (hand away): the goal Q* (4,); returns the hole's centre
        (3,) in the base frame, triangulated from its image through each plate."""
        self.plates = list(self._ask("plate", not_before_ns).plates)
        lines = [plate_lines(np.asarray(p.corners_px, float), BOARD_PLATE_SIZE_M)
                 for p in self.plates]  # fmt: skip
        centre_px = [pl.project(np.asarray(self.hole_centre_plate_m))[0] for pl in lines]
        centre = triangulate(self.Ms, centre_px)
        h = self._ask("hole", not_before_ns, hole_centre_plate_m=self.hole_centre_plate_m,
                      hole_radius_m=self.hole_radius_m).hole  # fmt: skip
        self.hole_seen = list(h)
        n = board_normal(self.Ms, [pl.corners_px[3] for pl in lines],
                         [pl.corners_px[2] for pl in lines])  # fmt: skip
        self.goal = assembly_goal(self.Ms, [x.tangent_px for x in h], n, self.hole_radius_m,
                                  self.peg_radius_m, self.spec.hover_m,
                                  tangent=self.spec.rule != "centre")  # fmt: skip
        self.record.update({
            "plates": [{"corners_px": p.corners_px, "vanishing_h": p.vanishing_h}
                       for p in self.plates],
            "hole_centre_base_m": centre.tolist(),
            "hole_tangent_px": [list(x.tangent_px) for x in h],
            "hole_ellipses": [{"a_px": x.a_px, "b_px": x.b_px, "coverage": x.coverage,
                               "rms_px": x.rms_px} for x in h],
            "normal_base": self.goal.normal_base.tolist(),
            "q_star_px": self.goal.q_star_px.tolist(),
            "goal_base_m": self.goal.goal_base_m.tolist(),
        })  # fmt: skip
        return centre

    def _measure(self, tip: np.ndarray, not_before_ns: int) -> np.ndarray:
        circle = bottom_circle(tip, self.bottom_from_tip_m, self.peg_radius_m)
        outlines = [[(float(x), float(y)) for x, y in project(M, circle)] for M in self.Ms]
        r = self._ask("peg", not_before_ns, peg_outline_px=outlines, hole_seen=self.hole_seen)
        return np.array([*r.peg[0].tangent_px, *r.peg[1].tangent_px])

    def _measure_checked(self, tip: np.ndarray, not_before_ns: int,
                         predicted: np.ndarray | None) -> tuple[np.ndarray, str]:  # fmt: skip
        """Q(t), checked against where the last measurement and the motion since put it
        (``predicted``, eq. 9's linear step): a measurement off by more than the jump
        limit is taken again on a fresh frame; two that agree stand (the prediction was
        wrong), else the one nearer the prediction. Returns Q and a note."""
        q = self._measure(tip, not_before_ns)
        if predicted is None:
            return q, ""
        off = float(np.max(np.abs(q - predicted)))
        if off <= self.spec.jump_px:
            return q, ""
        q2 = self._measure(tip, time.time_ns())
        if float(np.max(np.abs(q2 - q))) <= 2.0:
            return q2, f"jumped {off:.1f} px from the prediction, confirmed"
        if float(np.max(np.abs(q2 - predicted))) <= self.spec.jump_px:
            return q2, f"a measurement {off:.1f} px off the prediction retaken"
        raise ServoError(f"the peg's measurement jumps ({off:.1f} px, then "
                         f"{float(np.max(np.abs(q2 - predicted))):.1f} px from where the "
                         "motion puts it): is it slipping in the gripper?")  # fmt: skip

    def run(self, start_tip_base_m: np.ndarray) -> dict[str, Any]:
        """Cycles from the hand tip at ``start_tip_base_m`` until converged; the record's
        ``cycles`` (tip, Q, error, C each), ``aligned_ns`` (the last stop's settle
        instant), ``error_px``. ServoError when it does not converge."""
        c, sp = self.ctx.client, self.spec
        reply = c.move_to(start_tip_base_m, self.quat_tip_base)
        tip, done = np.array(reply.arm.p_tip_base_m), int(reply.done_ns)  # type: ignore[union-attr]
        cycles: list[dict[str, Any]] = []
        self.record["cycles"] = cycles
        t0 = time.monotonic()
        misses = 0
        predicted: np.ndarray | None = None
        for k in range(sp.max_cycles + 1):
            try:
                q, note = self._measure_checked(tip, done, predicted)
            except ServoError as exc:
                misses += 1
                log.warning("assembly cycle %d: %s", k, exc)
                if misses >= 2:
                    raise
                continue
            misses = 0
            err = float(np.linalg.norm(self.goal.q_star_px - q))
            rec: dict[str, Any] = {"tip_base_m": tip.tolist(), "q_px": q.tolist(),
                                   "error_px": round(err, 3)}  # fmt: skip
            if note:
                rec["note"] = note
                log.warning("assembly cycle %d: %s", k, note)
            cycles.append(rec)
            self.ctx.status("assemble", k, tip.tolist(), q.tolist(),
                            message=f"|Q* - Q| {err:.2f} px")  # fmt: skip
            recent = [x["error_px"] for x in cycles[-1 - sp.stall_cycles:-1]]
            stalled = (err <= sp.stall_px and len(recent) == sp.stall_cycles
                       and err >= min(recent))  # fmt: skip
            if err <= sp.eta_px or stalled:
                self.record.update({"aligned_ns": done, "error_px": err, "stalled": stalled,
                                    "servo_s": round(time.monotonic() - t0, 1)})  # fmt: skip
                return self.record
            if k == sp.max_cycles:
                break
            x_peg = triangulate(self.Ms, [q[:2], q[2:]])
            step = control_step(self.Ms, x_peg, q, self.goal.q_star_px, sp.s, sp.max_step_m)
            if not np.all(np.isfinite(step)):
                raise ServoError(f"assembly cycle {k}: the control is not finite ({step})")
            rec["c_m"] = step.tolist()
            reply = c.move_to(tip + step, self.quat_tip_base)
            new_tip = np.array(reply.arm.p_tip_base_m)  # type: ignore[union-attr]
            predicted = q + stacked_jacobian(self.Ms, x_peg) @ (new_tip - tip)
            tip, done = new_tip, int(reply.done_ns)
        errs = [round(x["error_px"], 2) for x in cycles]
        raise ServoError(f"the peg did not reach its place over the hole in {sp.max_cycles} "
                         f"cycles (|Q* - Q| per cycle: {errs} px)")  # fmt: skip


def start_tip(centre_base_m: np.ndarray, bottom_from_tip_m: np.ndarray, hover_m: float,
              plate_z_m: float) -> np.ndarray:  # fmt: skip
    """(3,) the hand tip putting the peg's bottom face ``hover_m`` over the plate (its
    top at ``plate_z_m``, the hole's triangulated height) above ``centre_base_m``."""
    bottom = np.array([centre_base_m[0], centre_base_m[1], plate_z_m + hover_m])
    if not math.isfinite(float(bottom.sum())):
        raise ServoError("the hole's place is not finite")
    return bottom - np.asarray(bottom_from_tip_m, float)
