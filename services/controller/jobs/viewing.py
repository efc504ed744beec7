"""The arm's and head's side of the shape inspection (Section 7): the viewing set-up, the
carry onto the optical axis, the approach on the fingers' width, the standardising turn,
and the view against its background.

The loops are the paper's equations 1-3 with scalar Q, Q* and C and the Jacobian 1, the
servo factor s setting the step: C is the face's offset along the axis (towards the
camera: smaller), Q the finger width in px (larger nearer), so C(t+1) = C(t) - s (Q* - Q);
then C is the turn about the axis and Q the fingers' tilt from the image's vertical,
C(t+1) = C(t) - s (Q - Q*) with Q* = 0 (a turn by +a about the viewing direction, right
hand, turns the fingers' image by +a: image x right, y down, the view along +z).

The viewing set-up (``inspection_setup.json`` beside the calibration, with the finger
pattern ``finger_pattern.npz``) is made once per calibration with the empty hand: the face
place of the standard view near the near end of the field of sharp view, the finger width
Q* there, and the pattern (the hand in view, then out of view). The head is zoomed in for
every step and put back as it was at the end (:meth:`Viewer.restore_head`).
"""

from __future__ import annotations

import json
import logging
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from protocol.messages import HeadState, InspectReply
from services.controller.jobs.context import JobContext
from vservo import calib
from vservo.calib.files import save_json_atomic
from vservo.cell import ARM_BOX, GRASP, INSPECTION, InspectionSpec
from vservo.cell.handling import matrix_quat
from vservo.errors import InspectionError
from vservo.handling.viewing import ViewAxis, fingers_m_per_px, rotate_about, view_pose

__all__ = ["SETUP_FORMAT", "Setup", "Viewer", "restore_head", "setup_paths"]

log = logging.getLogger("vservo.controller")

SETUP_FORMAT = "vservo-inspection-setup"
SETUP_VERSION = 2
PATTERN_OPENING_M = 0.040
"""The jaws' opening while the finger pattern is taken (the pattern is matched to any)."""
MAX_TILT_RAD = math.radians(40.0)
"""Fingers tilted more than this in the image are not the standard view's: refused, not
turned (a turn that large would be a different wrist configuration)."""
PATTERN_FACE_TOOL_M = (-GRASP.height_m, 0.0, -0.025)
"""Where a typical held object's face would be in the tool frame for the empty-hand view."""


def setup_paths(calibration_path: str) -> tuple[str, str]:
    """(set-up JSON, finger pattern) beside the calibration file."""
    d = os.path.dirname(os.path.abspath(calibration_path))
    return os.path.join(d, "inspection_setup.json"), os.path.join(d, "finger_pattern.npz")


@dataclass
class Setup:
    """One viewing set-up: where the standard view is and what it looks like."""

    calibration_created: str
    zoom_m: float
    offset_m: float
    """The standard view's face offset along the axis."""
    q_star_px: float
    """The finger width there: the approach's goal."""
    pattern_path: str
    created: str = ""
    roll_rad: float = 0.0
    """The turn that stood the empty fingers vertical: every inspection starts from it."""
    fingers: dict[str, Any] = field(default_factory=dict)

    def save(self, path: str) -> None:
        save_json_atomic(path, {"format": SETUP_FORMAT, "version": SETUP_VERSION,
                                **asdict(self)}, prefix=".inspection-")  # fmt: skip

    @staticmethod
    def load(path: str) -> Setup | None:
        """The set-up at ``path``, None when there is none or it is of another format."""
        try:
            with open(path) as fh:
                raw = json.load(fh)
            if raw.pop("format", "") != SETUP_FORMAT or raw.pop("version", 0) != SETUP_VERSION:
                return None
            return Setup(**raw)
        except (OSError, ValueError, TypeError):
            return None


@dataclass
class Cycle:
    """One cycle of a scalar servo, for the record."""

    q: float
    c: float
    step: float


def restore_head(ctx: JobContext, h: HeadState) -> None:
    """The head back as ``h`` has it (pan, tilt, vergence, zoom, focus); waits until settled."""
    ctx.client.head(pan_rad=h.pan_rad, tilt_rad=h.tilt_rad, vergence_rad=h.vergence_rad,
                    focal_length_m=h.focal_length_m,
                    focus_distance_m=h.focus_distance_m)  # fmt: skip


class Viewer:
    """The inspection's motions and views for one job."""

    def __init__(self, ctx: JobContext, cal: calib.Calibration,
                 spec: InspectionSpec = INSPECTION) -> None:  # fmt: skip
        self.ctx = ctx
        self.cal = cal
        self.spec = spec
        self.axis = ViewAxis.of(cal.cameras[spec.camera])
        self.head0: HeadState = ctx.client.head_state()
        self.box = ARM_BOX.grown(-spec.box_margin_m)
        self.images_dir = os.path.join(ctx.run_dir, "images") if ctx.run_dir else ""

    # ------------------------------------------------------------ head

    def _pair(self, mine: float, theirs: tuple[float, float]) -> tuple[float, float]:
        return (mine, theirs[1]) if self.spec.camera == 0 else (theirs[0], mine)

    def zoom_in(self, face_base_m: np.ndarray) -> None:
        """The inspection's focal length, focused on ``face_base_m``."""
        h = self.head0
        self.ctx.client.head(
            focal_length_m=self._pair(self.spec.zoom_m, h.focal_length_m),
            focus_distance_m=self._pair(self.axis.distance(face_base_m), h.focus_distance_m),
        )  # fmt: skip

    def zoom_in_while(self, face_base_m: np.ndarray, move: Callable[[], object]) -> None:
        """:meth:`zoom_in` and ``move`` (an arm motion) at the same time: the head's zoom
        motor takes seconds and needs nothing of the arm."""
        errors: list[BaseException] = []

        def zoom() -> None:
            try:
                self.zoom_in(face_base_m)
            except BaseException as exc:  # re-raised in the job's thread
                errors.append(exc)

        t = threading.Thread(target=zoom, name="zoom", daemon=True)
        t.start()
        try:
            move()
        finally:
            t.join(60.0)
        if errors:
            raise errors[0]

    def focus_on(self, face_base_m: np.ndarray) -> None:
        h = self.head0
        self.ctx.client.head(
            focus_distance_m=self._pair(self.axis.distance(face_base_m), h.focus_distance_m))

    def restore_head(self) -> None:
        restore_head(self.ctx, self.head0)

    # ------------------------------------------------------------ arm

    def offsets(self, face_tool_m: np.ndarray, R: np.ndarray) -> tuple[float, float]:
        """(near, far) face offsets the hand may take along the axis: the field of sharp
        view where the arm's box holds the hand tip."""
        lo, hi = self.axis.tip_range(np.asarray(face_tool_m), R, self.box)
        near, far = max(self.axis.near_offset_m, lo), min(self.axis.far_offset_m, hi)
        if far - near < 2.0 * self.spec.near_margin_m:
            raise InspectionError(
                f"the field of sharp view reachable along the optical axis is only "
                f"{1e3 * (far - near):.0f} mm long (near {near:+.3f}, far {far:+.3f} m): "
                "recalibrate with the head nearer the working space"
            )
        return near, far

    def move(self, tip: np.ndarray, R: np.ndarray, speed: float = 1.0) -> int:
        """The hand to (tip, R); the instant it settled."""
        q = matrix_quat(R).tolist()
        return int(self.ctx.client.move_to(tip, q, speed_scale=speed).done_ns)

    def fingers(self, not_before_ns: int, opening_m: float) -> tuple[float, float, float]:
        """(finger width px, tilt from the image's vertical rad, m per px at the fingers)
        in a fresh frame, the jaws ``opening_m`` apart.

        The width is the fingers' known width at the scale of their outer edges
        (:func:`vservo.handling.viewing.fingers_m_per_px`)."""
        cam = self.spec.camera
        f = self.ctx.client.measure(not_before_ns, kinds=["hand_tip"])
        p = f.get("hand_tip", cam)
        if p is None or not p.found:
            why = p.reason if p is not None else "not measured"
            raise InspectionError(f"the fingers were not found in camera {cam}: {why}")
        m_per_px = fingers_m_per_px(f.scalars[f"finger_gap_px_{cam}"],
                                    f.scalars[f"finger_width_px_{cam}"], opening_m,
                                    GRASP.finger_width_m)  # fmt: skip
        tilt = math.remainder(f.scalars[f"hand_direction_rad_{cam}"] - math.pi / 2, 2 * math.pi)
        return GRASP.finger_width_m / m_per_px, float(tilt), float(m_per_px)

    def approach(self, face_tool_m: np.ndarray, roll_rad: float, q_star_px: float,
                 start_m: float, near_m: float, far_m: float, task: str = "inspect"
                 ) -> tuple[float, list[Cycle], int]:  # fmt: skip
        """The servo along the axis until the finger width is Q*: (final offset, cycles,
        settled instant). Stops at the near end with what it reached."""
        sp = self.spec
        t = start_m
        tip, R = view_pose(self.axis, face_tool_m, t, roll_rad)
        done = self.move(tip, R)
        cycles: list[Cycle] = []
        opening = float(self.ctx.client.arm_state().gripper_width_m)
        for k in range(sp.max_cycles):
            q, _, _ = self.fingers(done, opening)
            err = q_star_px - q
            log.info("%s: approach %d: finger width %.3f px (Q* %.3f) at offset %+.4f m", task,
                     k, q, q_star_px, t)  # fmt: skip
            step = float(np.clip(-sp.servo_factor_m_per_px * err, -sp.max_step_m, sp.max_step_m))
            t_next = float(np.clip(t + step, near_m, far_m))
            cycles.append(Cycle(q, t, t_next - t))
            self.ctx.status(task, k, self.axis.at(t).tolist(), [q],
                            message=f"approach: finger width {q:.2f} px, Q* {q_star_px:.2f}")
            if abs(err) <= sp.width_tolerance_px or abs(t_next - t) < 1e-4:
                return t, cycles, done
            t = t_next
            tip, R = view_pose(self.axis, face_tool_m, t, roll_rad)
            self.focus_on(self.axis.at(t))
            done = self.move(tip, R)
        raise InspectionError(
            f"the approach along the optical axis did not reach the finger width "
            f"{q_star_px:.2f} px in {sp.max_cycles} cycles (last {cycles[-1].q:.2f} px)"
        )

    def standardise(self, face_tool_m: np.ndarray, offset_m: float, roll_rad: float,
                    task: str = "inspect") -> tuple[float, list[Cycle], int]:  # fmt: skip
        """The turn about the optical axis until the fingers stand vertical in the image:
        (final roll, cycles, settled instant)."""
        sp = self.spec
        roll = roll_rad
        tip, R = view_pose(self.axis, face_tool_m, offset_m, roll)
        done = self.move(tip, R)
        cycles: list[Cycle] = []
        opening = float(self.ctx.client.arm_state().gripper_width_m)
        for k in range(sp.max_cycles):
            _, tilt, _ = self.fingers(done, opening)
            if abs(tilt) > MAX_TILT_RAD:
                raise InspectionError(
                    f"the fingers point {math.degrees(tilt):+.0f} deg off down in the image: "
                    "not the standard view (the camera does not see the hand as calibrated?)"
                )
            step = -sp.rotate_factor * tilt
            log.info("%s: turn %d: fingers %+.3f deg off vertical at roll %+.3f deg", task, k,
                     math.degrees(tilt), math.degrees(roll))  # fmt: skip
            cycles.append(Cycle(tilt, roll, step))
            self.ctx.status(task, k, [roll], [tilt], message=f"standardise: fingers "
                            f"{math.degrees(tilt):+.2f} deg off vertical")  # fmt: skip
            if abs(tilt) <= sp.tilt_tolerance_rad:
                return roll, cycles, done
            roll += step
            tip, R = rotate_about(tip, R, self.axis.at(offset_m), self.axis.direction_base, step)
            done = self.move(tip, R)
        raise InspectionError(
            f"the fingers did not stand vertical in {sp.max_cycles} turns "
            f"(last {math.degrees(cycles[-1].q):+.2f} deg)"
        )

    def out_of_view(self, tip: np.ndarray, R: np.ndarray) -> int:
        """The hand sideways out of the zoomed view (same height, same turn)."""
        away = np.array([tip[0], self.spec.out_of_view_y_m, tip[2]])
        return self.move(away, R)

    def step(self, action: str, not_before_ns: int, setup_path: str,
             opening_m: float = 0.0) -> InspectReply:  # fmt: skip
        """One inspection step of the features service (its images into the run directory's
        ``images/``); InspectionError with its reason when refused."""
        r = self.ctx.client.inspect(action, not_before_ns, setup_path=setup_path,
                                    opening_m=opening_m, camera=self.spec.camera,
                                    record_dir=self.images_dir)  # fmt: skip
        if not r.ok:
            raise InspectionError(r.message)
        return r

    # ------------------------------------------------------------ set-up

    def ensure_setup(self, calibration_path: str, renew: bool = False) -> tuple[Setup, bool]:
        """The viewing set-up of this calibration (made now, with the empty hand, when
        there is none, it belongs to another calibration or zoom, or ``renew``); True when
        it was made now."""
        path, pattern = setup_paths(calibration_path)
        s = None if renew else Setup.load(path)
        if (s is not None and s.calibration_created == self.cal.created
                and abs(s.zoom_m - self.spec.zoom_m) < 1e-9 and os.path.exists(s.pattern_path)):
            return s, False
        t0 = time.monotonic()
        c = self.ctx.client
        face_tool = np.array(PATTERN_FACE_TOOL_M)
        _, R0 = view_pose(self.axis, face_tool, 0.0)
        near, _ = self.offsets(face_tool, R0)
        offset = near + self.spec.near_margin_m
        c.gripper(PATTERN_OPENING_M)
        self.zoom_in(self.axis.at(offset))
        roll, turns, _ = self.standardise(face_tool, offset, 0.0, task="inspect_setup")
        tip, R = view_pose(self.axis, face_tool, offset, roll)
        done = self.move(tip, R)
        widths = []
        opening = float(c.arm_state().gripper_width_m)
        for _ in range(3):  # Q* is the goal of every approach: averaged over fresh frames
            w, _, _ = self.fingers(done, opening)
            widths.append(w)
            done = time.time_ns()
        view = self.step("pattern_view", done, pattern, opening)
        away = self.out_of_view(tip, R)
        self.step("pattern_background", away, pattern, opening)
        assert view.fingers is not None
        s = Setup(
            calibration_created=self.cal.created, zoom_m=self.spec.zoom_m, offset_m=offset,
            q_star_px=float(np.mean(widths)), pattern_path=pattern, roll_rad=roll,
            created=time.strftime("%Y-%m-%dT%H:%M:%S"),
            fingers={"tip_px": list(view.fingers.tip_px), "widths_px": widths,
                     "turns": len(turns), "roll_rad": roll,
                     "wall_s": round(time.monotonic() - t0, 1)},
        )  # fmt: skip
        s.save(path)
        log.info("inspection set-up made: Q* %.2f px at offset %+.3f m (%s)", s.q_star_px,
                 offset, path)  # fmt: skip
        return s, True
