"""The ``servo_spot`` job (Section 10): servo the hand tip onto the light spot.

Q* is the light spot detected in both images, Q the hand tip; the stacked Jacobian of
eq. (11) on the calibrated M1, M2 and the control law of eq. (10) move the hand until
``||Q* - Q|| <= eta`` (or a cycle limit, or exactly ``fixed_cycles``), with Broyden's
Jacobian update and an adaptive servo factor as options (:mod:`.options`).
"""

from __future__ import annotations

import logging
from dataclasses import asdict
from typing import Any

import numpy as np

from services.controller.jobs.context import JobContext
from services.controller.jobs.options import servo_options
from services.controller.jobs.params import (
    Params,
    bool_param,
    float_param,
    int_param,
    str_param,
)
from services.controller.jobs.stereo_sensor import StereoSensor, sensor_limits
from services.controller.stepper import ArmStepper
from vservo import calib
from vservo.errors import ServoError
from vservo.vs import (
    CycleRecord,
    ServoOutcome,
    ServoResult,
    pinv,
    run_servo,
    stacked_jacobian,
    stereo_point_task,
)

__all__ = ["cycles_json", "job_servo_spot"]

log = logging.getLogger("vservo.controller")


def cycles_json(res: ServoResult) -> list[dict[str, Any]]:
    """Every cycle of a servo run as JSON-ready dicts."""
    return [
        {
            "cycle": c.cycle,
            "state": c.state.tolist(),
            "q": c.q.tolist(),
            "q_star": c.q_star.tolist(),
            "control": c.control.tolist(),
            "error_norm": c.error_norm,
            "gain": c.gain,
            "applied": c.applied,
            "stamps": dict(c.stamps),
            "confidence": c.confidence,
            "jacobian_note": c.jacobian_note,
            "predicted": c.predicted,
        }
        for c in res.cycles
    ]


def job_servo_spot(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """Section 10: servo the hand tip onto the light spot with the stacked Jacobian.

    Parameters: ``calibration`` (file), ``goal_each_cycle`` (Q* measured in every frame
    rather than once at the start), ``perspective`` (each hand tip corrected for the
    fingers' depth difference, :mod:`vservo.vs.perspective`; default on), ``s``, ``eta``
    (px, on ``||Q* - Q||``), ``eta_mm``
    (> 0: also stop once ``||J^+ (Q* - Q)||``, the distance left by the Jacobian's account,
    is below it: status "stopped", a success; with ``stall_ratio`` r > 0 only once the image
    error has also stopped falling, ``||Q*-Q||_t > r ||Q*-Q||_t-1``), ``max_cycles``;
    ``fixed_cycles`` = N > 0 runs exactly N cycles whatever the error (as the paper's
    Table 1: 11), which is then the job's success; ``broyden``, ``adaptive`` (see
    :func:`~services.controller.jobs.options.servo_options`). The job never looks at the
    world: its only stop criteria are image ones; an experiment judges the cycles from
    their stamps. Every cycle's arm-reported hand tip, Q, Q*, control, gain and stamps go
    to ``servo_spot.json``, also when the servo fails (then the job answers with the cause).

    Frames that do not show what the servo needs do not end it
    (:mod:`~services.controller.jobs.stereo_sensor`): a goal hidden at the start makes the
    hand step out of its way (``escapes``), a hidden goal later keeps the last one seen, a
    hand tip not found, not one 3D point (``max_residual_px``) or off its prediction
    (``jump_px``) is looked at again and then predicted, up to ``max_lost`` cycles in a row
    and ``max_lost_total`` in the run.
    """
    path = str_param(params, "calibration", ctx.calibration_path or calib.DEFAULT_PATH)
    cal = calib.load(path)
    s = float_param(params, "s", 0.5, 0.01, 2.0)
    eta = float_param(params, "eta", 0.3, 0.0, 50.0)
    max_cycles = int_param(params, "max_cycles", 30, 1, 500)
    fixed = int_param(params, "fixed_cycles", 0, 0, 500)
    eta_m = float_param(params, "eta_mm", 0.0, 0.0, 100.0) * 1e-3
    stall = float_param(params, "stall_ratio", 0.0, 0.0, 1.0)
    goal_each_cycle = bool_param(params, "goal_each_cycle", True)
    perspective = bool_param(params, "perspective", True)
    broyden, adaptive = servo_options(params, s)
    if fixed:
        eta, eta_m, max_cycles = 0.0, 0.0, fixed
    head = ctx.client.head_state()
    moved = cal.head_moved(head)
    if moved:
        log.warning(
            "the head moved since calibration (%s): servoing on stale matrices", "; ".join(moved)
        )
    arm = ArmStepper(ctx.client, "servo_spot", settle=True)
    # A calibration whose two cameras are one (a copied matrix) cannot servo in depth:
    # refused before anything moves or is measured (its stereo checks would fail first).
    pinv(stacked_jacobian((cal.M1, cal.M2), arm.p_base_m))
    sensor = StereoSensor(
        arm, (cal.M1, cal.M2), sensor_limits(params, ctx.min_confidence), goal_each_cycle,
        perspective,
    )
    q_star = sensor.find_goal()
    task = stereo_point_task(
        cal.M1,
        cal.M2,
        q_star=q_star,
        s=s,
        eta=eta,
        max_cycles=max_cycles,
        name="servo_spot",
        divergence_ratio=20.0,
        broyden=broyden,
        adaptive_gain=adaptive,
    )

    def actuate(c: np.ndarray) -> np.ndarray:
        return arm.move_to(arm.p_base_m + c)

    errors: list[float] = []

    def near_enough(rec: CycleRecord) -> bool:
        # ||J^+ (Q* - Q)||, the distance the Jacobian says is left: the part of the image
        # error that a motion can remove. The rest (detections not exactly consistent with
        # one 3D point, 0.1-0.5 px here) is out of any motion's reach, so on the image error
        # alone a tight eta would never be met. A stale Jacobian can understate the depth
        # left, though (1 mm of depth is ~0.2 px of disparity), so with ``stall_ratio`` the
        # servo also waits until the image error has stopped falling: at the noise floor.
        if rec.predicted:
            return False
        errors.append(rec.error_norm)
        if not (eta_m > 0.0 and rec.applied):
            return False
        if float(np.linalg.norm(rec.control)) >= eta_m * rec.gain:
            return False
        return stall <= 0.0 or (len(errors) > 1 and errors[-1] > stall * errors[-2])

    res = run_servo(
        task,
        sensor.measure,
        actuate,
        arm.p_base_m,
        on_cycle=lambda r: ctx.publish_cycle("servo_spot", r, arm.p_base_m),
        stop_when=near_enough,
    )
    sensed = sensor.summary()
    ok = res.ok or (bool(fixed) and res.status is ServoOutcome.MAX_CYCLES)
    out = ctx.write_json(
        "servo_spot.json",
        {
            "ok": ok,
            "converged": res.converged,
            "status": str(res.status),
            "reason": res.reason,
            "final_p_tip_base_m": arm.p_base_m.tolist(),
            "final_done_ns": arm.done_ns,
            "q_star": q_star.tolist(),
            "goal_each_cycle": goal_each_cycle,
            **sensed,
            "final_error_px": res.final_error,
            "head_moved": moved,
            "s": s,
            "eta": eta,
            "eta_mm": eta_m * 1e3,
            "stall_ratio": stall,
            "max_cycles": max_cycles,
            "fixed_cycles": fixed,
            "broyden": None if broyden is None else asdict(broyden),
            "adaptive": None if adaptive is None else asdict(adaptive),
            "cycles": cycles_json(res),
            "stages_ms": arm.stages_ms(),
        },
    )
    ctx.status(
        "servo_spot", len(res.cycles), arm.p_base_m.tolist(), [], done=True, message=res.reason
    )
    if not ok:
        raise ServoError(f"light-spot servo did not converge: {res.reason}")
    return out, {
        "cycles": len(res.cycles),
        "actuations": res.n_actuations,
        "final_error_px": round(res.final_error, 3),
        "x_m": float(arm.p_base_m[0]),
        "y_m": float(arm.p_base_m[1]),
        "z_m": float(arm.p_base_m[2]),
    }
