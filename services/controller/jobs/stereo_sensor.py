"""The measurement side of the light-spot servo (f_ms, eq. 3) when frames do not always
show what the servo needs.

A frame is judged before it drives the arm. Q (the hand tip) counts as measured when it
is found in both images above the confidence limit, its two images are one 3D point by
the calibration (:func:`~vservo.vs.tracking.stereo_residual_px`) and it lies where the last
measurement and the motion since say it should, within a margin that grows with the
motion (a stale M after a head disturbance predicts the step only roughly). A frame that
fails any of these is looked at once more (a new frame: a detector fooled by one frame's
noise is not fooled twice); a second failure makes this cycle's Q the prediction
(:class:`~vservo.vs.tracking.PointTrack`), marked ``predicted`` so the loop neither
converges nor updates a Jacobian on it. That prediction also says which way the hand went
when it left an image at the border: the control on it brings the hand back towards the
goal, which is in view. More than ``max_lost`` predicted cycles in a row, or
``max_lost_total`` in one run, end the servo with the detector's reasons.

Q* (the light spot) is measured in every frame that shows it in both images and as one 3D
point; while the arm hides it, the last one is kept, with its age. A goal not seen at the
start (the hand in front of it) makes the hand step out of the way -- sideways in the
image that misses it, by the hand's width, as M's Jacobian (eq. 9) computes it, then up --
and look again, before the servo gives up.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from protocol.messages import Features
from services.controller.jobs.detections import finger_ends_px, spot_px, tip_px
from services.controller.jobs.params import Params, float_param, int_param
from services.controller.stepper import ArmStepper
from vservo.cell import WORKING_SPACE
from vservo.errors import ServoError
from vservo.vs import Measurement, jacobian
from vservo.vs.arrays import FloatArray
from vservo.vs.perspective import midpoint_correction_px
from vservo.vs.tracking import PointTrack, stereo_residual_px

__all__ = ["SensorLimits", "StereoSensor", "sensor_limits"]

log = logging.getLogger("vservo.controller")

HAND_WIDTH_M = 0.10
"""How wide the hand (open fingers and gripper body) hides the scene behind it."""
HAND_HEIGHT_M = 0.12
"""How far above its tip the hand (fingers and gripper body) hides the scene."""


@dataclass(frozen=True)
class SensorLimits:
    """When a frame's measurement is believed (see the module docstring)."""

    min_confidence: float = 0.5
    max_residual_px: float = 4.0
    """Largest stereo reprojection error of a believed point (px)."""
    jump_px: float = 12.0
    """A hand tip further than this from its prediction ..."""
    jump_ratio: float = 0.5
    """... plus this fraction of the predicted step is looked at again."""
    max_lost: int = 3
    """Predicted hand-tip cycles in a row at most ..."""
    max_lost_total: int = 10
    """... and in one run."""
    escapes: int = 3
    """Moves out of the goal's way at the start before giving up."""


def sensor_limits(params: Params, min_confidence: float) -> SensorLimits:
    """The job parameters ``max_residual_px``, ``jump_px``, ``max_lost``,
    ``max_lost_total``, ``escapes`` (defaults: :class:`SensorLimits`)."""
    d = SensorLimits()
    return SensorLimits(
        min_confidence=min_confidence,
        max_residual_px=float_param(params, "max_residual_px", d.max_residual_px, 0.1, 100.0),
        jump_px=float_param(params, "jump_px", d.jump_px, 0.5, 1000.0),
        jump_ratio=d.jump_ratio,
        max_lost=int_param(params, "max_lost", d.max_lost, 0, 50),
        max_lost_total=int_param(params, "max_lost_total", d.max_lost_total, 0, 500),
        escapes=int_param(params, "escapes", d.escapes, 0, 3),
    )


@dataclass
class StereoSensor:
    """Measures Q and Q* for the stereo light-spot servo through ``arm`` (see module)."""

    arm: ArmStepper
    Ms: tuple[FloatArray, FloatArray]
    limits: SensorLimits = field(default_factory=SensorLimits)
    goal_each_cycle: bool = True
    perspective: bool = True
    """Correct each hand tip for the fingers' depth difference (:meth:`_perspective`): with
    the area-refined boundaries it lowers the servo's end error over the envelope (issue
    10's note: 2 of 40 trials over 1 mm instead of 5)."""

    def __post_init__(self) -> None:
        self.tip = PointTrack(self.Ms, moves_with_hand=True)
        self.goal = PointTrack(self.Ms, moves_with_hand=False)
        self.remeasured = 0
        """Frames looked at again because the first did not convince."""
        self.escape_moves: list[list[float]] = []
        """The moves (m) made at the start to uncover the goal."""
        self.residuals_px: list[float] = []
        """Every measured hand tip's stereo residual (px), for the record."""
        self.perspective_px: list[float] = []
        """The largest perspective correction (px) of each corrected hand tip."""
        self.perspective_skipped = 0
        """Hand tips measured without it (no finger ends sent, or none that matched)."""
        self._lost_run = 0
        self._first: Features | None = None

    # --- the goal -----------------------------------------------------------------------

    def _goal_in(self, f: Features) -> tuple[np.ndarray | None, str]:
        try:
            q = np.concatenate([spot_px(f, 0), spot_px(f, 1)])
        except ServoError as exc:
            return None, str(exc)
        r = stereo_residual_px(self.Ms, q)
        if not r <= self.limits.max_residual_px:
            return None, (
                f"light spot images are not one point (stereo residual {r:.1f} px > "
                f"{self.limits.max_residual_px:g} px): partly hidden in one image"
            )
        return q, ""

    def find_goal(self) -> np.ndarray:
        """(4,) Q* at the start, stepping the hand out of the way if it hides the goal."""
        f = self.arm.measure(("hand_tip", "light_spot"))
        q_star, why = self._goal_in(f)
        tried = [why]
        if q_star is None:
            for target in self._escape_targets(f)[: self.limits.escapes]:
                step = target - self.arm.p_base_m
                log.info("goal not seen (%s): moving the hand by %s m out of its way", why, step)
                self.escape_moves.append(step.tolist())
                self.arm.move_to(target)
                f = self.arm.measure(("hand_tip", "light_spot"))
                q_star, why = self._goal_in(f)
                if q_star is not None:
                    break
                tried.append(why)
        if q_star is None:
            moved = (
                f"; still not seen after {len(self.escape_moves)} move(s) of the hand out of"
                f" its way ({'; '.join(tried[1:])})"
                if self.escape_moves
                else "; no move out of its way stays inside the working space"
            )
            raise ServoError("goal lost from view: " + tried[0] + moved)
        self.goal.update(q_star, self.arm.p_base_m)
        self._first = f
        return q_star

    def _escape_targets(self, f: Features) -> list[np.ndarray]:
        """Places that uncover the goal in the image that misses it (the hand moved
        sideways in that image by its width, either way, or up by its height), inside the
        working space, nearest its centre first."""
        p = self.arm.p_base_m
        cams = [k for k in (0, 1) if (g := f.get("light_spot", k)) is None or not g.found]
        J = jacobian(self.Ms[cams[0] if cams else 0], p)  # (2, 3) px/m
        px_per_m = float(np.linalg.norm(J[0]))
        image_steps = (
            (HAND_WIDTH_M * px_per_m, 0.0),
            (-HAND_WIDTH_M * px_per_m, 0.0),
            (0.0, -HAND_HEIGHT_M * px_per_m),  # image y grows downwards
        )
        J_pinv = np.linalg.pinv(J)
        lo, hi = WORKING_SPACE.lo + 0.005, WORKING_SPACE.hi - 0.005
        centre = np.asarray(WORKING_SPACE.centre_base_m)
        out = []
        for d in image_steps:
            step = J_pinv @ np.array(d)
            # Near the working space's faces a step is cut to it; one cut to under half
            # its length would not clear the hand's width, and another way will.
            t = np.clip(p + step, lo, hi)
            if np.linalg.norm(t - p) >= 0.5 * np.linalg.norm(step):
                out.append(t)
        return sorted(out, key=lambda t: float(np.linalg.norm(t - centre)))

    # --- the hand tip -------------------------------------------------------------------

    def _tip_in(self, f: Features) -> tuple[np.ndarray | None, str]:
        try:
            q = np.concatenate(
                [tip_px(f, 0, self.limits.min_confidence), tip_px(f, 1, self.limits.min_confidence)]
            )
        except ServoError as exc:
            return None, str(exc)
        if self.perspective:
            q = self._perspective(f, q)
        r = stereo_residual_px(self.Ms, q)
        if not r <= self.limits.max_residual_px:
            return None, (
                f"hand tip images are not one point (stereo residual {r:.1f} px > "
                f"{self.limits.max_residual_px:g} px): a wrong edge in one image"
            )
        return q, ""

    def _perspective(self, f: Features, q: np.ndarray) -> np.ndarray:
        """Q moved from the finger ends' image midpoints to the images of their 3D midpoint
        (:mod:`vservo.vs.perspective`); unchanged when the ends were not sent or do not
        triangulate into a correction of a perspective's size."""
        e0, e1 = finger_ends_px(f, 0), finger_ends_px(f, 1)
        if e0 is None or e1 is None:
            self.perspective_skipped += 1
            return q
        corr = midpoint_correction_px(self.Ms, [e0, e1])
        if corr is None:
            self.perspective_skipped += 1
            return q
        self.perspective_px.append(float(np.abs(corr).max()))
        return q + corr.reshape(4)

    def _believable(self, q: np.ndarray) -> tuple[bool, str]:
        state = self.arm.p_base_m
        jump = self.tip.jump_px(q, state)
        allowed = self.limits.jump_px + self.limits.jump_ratio * self.tip.predicted_step_px(state)
        if jump <= allowed:
            return True, ""
        return False, f"hand tip {jump:.1f} px from where the motion puts it (> {allowed:.1f} px)"

    def measure(self, cycle: int) -> Measurement:
        """Q(t) and Q* of cycle ``cycle`` (cycle 0: the frame :meth:`find_goal` used)."""
        kinds = ("hand_tip", "light_spot") if self.goal_each_cycle else ("hand_tip",)
        f = self._first if (cycle == 0 and self._first is not None) else self.arm.measure(kinds)
        self._update_goal(f, cycle)
        q, why = self._tip_in(f)
        if q is not None:
            ok, why = self._believable(q)
            if not ok:
                q, f = self._second_look(kinds, q, f)
        else:
            q, f = self._second_look(kinds, None, f)
        if q is None:
            return self._predicted(f, cycle, why)
        self._lost_run = 0
        self.tip.update(q, self.arm.p_base_m)
        self.residuals_px.append(stereo_residual_px(self.Ms, q))
        assert self.goal.q is not None
        return Measurement(
            q=q, q_star=self.goal.q.copy(), stamps=self._stamps(f), confidence=_tip_conf(f)
        )

    def _second_look(
        self, kinds: tuple[str, ...], first: np.ndarray | None, f1: Features
    ) -> tuple[np.ndarray | None, Features]:
        """A new frame: its hand tip if it convinces (or repeats the first to 2 px), with
        the frame the cycle then stands for (its stamps); else None and the first frame."""
        self.remeasured += 1
        f2 = self.arm.measure(kinds)
        q2, _ = self._tip_in(f2)
        if q2 is None:
            return None, f1
        if first is not None and float(np.max(np.abs(q2 - first))) <= 2.0:
            # The same place twice: the motion was not what M predicted (a stale M), the
            # detection is real.
            return q2, f2
        ok, _ = self._believable(q2)
        return (q2, f2) if ok else (None, f1)

    def _predicted(self, f: Features, cycle: int, why: str) -> Measurement:
        self.tip.miss(why)
        self._lost_run += 1
        lim = self.limits
        if self._lost_run > lim.max_lost or self.tip.missed > lim.max_lost_total:
            raise ServoError(
                f"hand tip lost: {why} ({self._lost_run} cycle(s) in a row, "
                f"{self.tip.missed} in this run; limits {lim.max_lost} and {lim.max_lost_total})"
            )
        q = self.tip.predict(self.arm.p_base_m)
        log.info("cycle %d: %s; controlling on the predicted hand tip %s", cycle, why, q)
        assert self.goal.q is not None
        return Measurement(
            q=q, q_star=self.goal.q.copy(), stamps=self._stamps(f), confidence=0.0, predicted=True
        )

    def _update_goal(self, f: Features, cycle: int) -> None:
        if not self.goal_each_cycle or cycle == 0:
            return
        q_star, why = self._goal_in(f)
        if q_star is None:
            self.goal.miss(why)
            log.info(
                "cycle %d: %s; keeping the goal seen %d frame(s) ago", cycle, why, self.goal.age
            )
        else:
            self.goal.update(q_star, self.arm.p_base_m)

    def _stamps(self, f: Features) -> dict[str, float]:
        return {
            "capture_ns": float(f.capture_ns),
            "done_ns": float(self.arm.done_ns),
            "goal_age": float(self.goal.age),
        }

    def summary(self) -> dict[str, object]:
        """What the sensor did in this run, for the job's JSON."""
        return {
            "tip_predicted_cycles": self.tip.missed,
            "tip_missed_why": self.tip.notes,
            "goal_missed_cycles": self.goal.missed,
            "goal_missed_why": self.goal.notes,
            "frames_looked_at_again": self.remeasured,
            "measurements_asked_again": self.arm.retries,
            "escape_moves_m": self.escape_moves,
            "tip_residual_px_median": (
                float(np.median(self.residuals_px)) if self.residuals_px else None
            ),
            "tip_residual_px_max": float(max(self.residuals_px)) if self.residuals_px else None,
            "perspective": self.perspective,
            "perspective_corrected": len(self.perspective_px),
            "perspective_skipped": self.perspective_skipped,
            "perspective_px_max": max(self.perspective_px) if self.perspective_px else None,
            "limits": {k: getattr(self.limits, k) for k in self.limits.__dataclass_fields__},
        }


def _tip_conf(f: Features) -> float:
    return min((p.confidence for p in f.points if p.kind == "hand_tip"), default=float("nan"))
