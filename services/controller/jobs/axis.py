"""The optical axis of one camera by servoing (Section 5).

On each of two planes X = X1 and X = X2 the hand tip is servoed to the image centre of
the camera with the 2x2 Jacobian (columns Y, Z of eq. 9, inverted) and the control law of
eq. (10), the motion restricted to the plane; the two points reached lie on the viewing
ray of the image centre, the optical axis, which :func:`vservo.vs.optical_axis` draws
through them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from services.controller.jobs.context import JobContext
from services.controller.jobs.detections import tip_px
from services.controller.jobs.params import Params, float_param, int_param
from services.controller.stepper import ArmStepper
from vservo import calib
from vservo.cell import WORKING_SPACE
from vservo.errors import CalibrationError, ServoError
from vservo.vs import Measurement, ServoResult, optical_axis, plane_servo_task, run_servo

__all__ = ["AxisSettings", "axis_servo", "estimate_axis"]

log = logging.getLogger("vservo.controller")

MIN_PLANE_GAP_M = 0.05
"""Closer planes would give a poorly determined axis direction."""


@dataclass(frozen=True)
class AxisSettings:
    """The axis servo's planes and control: ``x1_m``, ``x2_m`` the planes X = const,
    ``s`` the servo factor, ``eta_px`` the stop on ``||Q* - Q||``, ``max_cycles``."""

    x1_m: float
    x2_m: float
    s: float = 0.9
    eta_px: float = 0.3
    max_cycles: int = 25

    @classmethod
    def from_params(cls, params: Params) -> AxisSettings:
        """``x1``, ``x2`` (defaults 20 mm inside the working space's X faces, far one
        first), ``axis_s``, ``axis_eta``, ``axis_max_cycles``."""
        lo, hi = float(WORKING_SPACE.lo[0]), float(WORKING_SPACE.hi[0])
        x1 = float_param(params, "x1", float(WORKING_SPACE.hi[0] - 0.02), lo, hi)
        x2 = float_param(params, "x2", float(WORKING_SPACE.lo[0] + 0.02), lo, hi)
        if abs(x1 - x2) < MIN_PLANE_GAP_M:
            raise ServoError(f"planes X1 = {x1} and X2 = {x2} must be at least 50 mm apart")
        return cls(
            x1_m=x1,
            x2_m=x2,
            s=float_param(params, "axis_s", 0.9, 0.05, 1.5),
            eta_px=float_param(params, "axis_eta", 0.3, 0.01, 10.0),
            max_cycles=int_param(params, "axis_max_cycles", 25, 1, 200),
        )


def axis_servo(
    ctx: JobContext,
    M: np.ndarray,
    cam: int,
    plane_x_m: float,
    settings: AxisSettings,
    image_size: tuple[int, int],
) -> tuple[np.ndarray, ServoResult]:
    """Servo the hand tip to the image centre of camera ``cam`` (M (3, 4)) on X = const.

    Returns the hand tip's place reached (3,) and the servo's record.
    """
    name = f"axis_cam{cam}_x{plane_x_m:.3f}"
    arm = ArmStepper(ctx.client, name)
    start = np.array([plane_x_m, *WORKING_SPACE.centre_base_m[1:]])
    arm.move_to(start)
    task = plane_servo_task(
        M,
        plane_x_m,
        image_size=image_size,
        s=settings.s,
        eta=settings.eta_px,
        max_cycles=settings.max_cycles,
        name=name,
        divergence_ratio=10.0,
    )

    def measure(_cycle: int) -> Measurement:
        f = arm.measure()
        return Measurement(
            q=tip_px(f, cam, ctx.min_confidence), stamps={"capture_ns": float(f.capture_ns)}
        )

    def actuate(c: np.ndarray) -> np.ndarray:
        p = arm.p_base_m + np.array([0.0, c[0], c[1]])
        p[0] = plane_x_m  # the motion is restricted to the plane
        return arm.move_to(p)[1:]

    res = run_servo(
        task,
        measure,
        actuate,
        arm.p_base_m[1:],
        on_cycle=lambda r: ctx.publish_cycle(name, r, arm.p_base_m),
    )
    if not res.converged:
        raise CalibrationError(
            f"optical-axis servo of camera {cam} on X = {plane_x_m:.3f} m failed: {res.reason}"
        )
    return arm.p_base_m.copy(), res


def estimate_axis(
    ctx: JobContext,
    M: np.ndarray,
    cam: int,
    settings: AxisSettings,
    image_size: tuple[int, int],
) -> calib.AxisEstimate:
    """Camera ``cam``'s optical axis through the points servoed on X1, then X2."""
    p1, r1 = axis_servo(ctx, M, cam, settings.x1_m, settings, image_size)
    p2, r2 = axis_servo(ctx, M, cam, settings.x2_m, settings, image_size)
    line = optical_axis(p1, p2)
    log.info(
        "camera %d optical axis through %s direction %s (%d + %d cycles)",
        cam,
        np.round(line.point, 4).tolist(),
        np.round(line.direction, 4).tolist(),
        len(r1.cycles),
        len(r2.cycles),
    )
    return calib.AxisEstimate(
        p1_base_m=p1.tolist(),
        p2_base_m=p2.tolist(),
        point_base_m=line.point.tolist(),
        direction_base=line.direction.tolist(),
        cycles=[len(r1.cycles), len(r2.cycles)],
        final_error_px=[r1.final_error, r2.final_error],
    )
