"""The calibration phase by servoing (Sections 4 and 5) and the light-spot servo (Section 10).

``calibrate``: the hand stops on equidistant places of the working space; the arm's own
hand-tip positions and the tips detected in both images give M1 and M2 by the DLT
(:func:`vservo.vs.estimate_projection`); then, per camera, the hand tip is servoed to
the image centre on two planes X = X1 and X = X2 with the 2x2 Jacobian (columns Y, Z of
eq. 9, inverted) and the two points reached define the optical axis; then the hand is
moved along that axis and the sharpness around the tip (variance of the Laplacian) gives
the near and far limits of the field of sharp view. The result goes to the calibration
file only when everything succeeded; on any failure the arm is stopped, the previous file
stays as it was and the job answers with the cause.

``servo_spot``: Q* is the light spot detected in both images, Q the hand tip; the stacked
Jacobian of eq. (11) on the calibrated M1, M2 and the control law of eq. (10) move the
hand until ``||Q* - Q|| <= eta`` (or a cycle limit, or exactly ``fixed_cycles``), with
Broyden's Jacobian update and an adaptive servo factor as options.

``look_and_move``: the baseline servoing beats: triangulate the light spot with M1, M2
and move there in one step.
"""

from __future__ import annotations

import logging
import math
import os
import time
from dataclasses import asdict
from typing import Any

import numpy as np

from protocol.messages import Calibrated, CalibratedCamera, Features, ServoStatus
from services.controller.jobs import JOBS, JobContext, Params, _write, collect_samples
from services.controller.stepper import ArmStepper
from vservo import calib
from vservo.cell import ARM_BOX, WORKING_SPACE
from vservo.errors import CalibrationError, ServoError
from vservo.runtime.client import CommandRejected
from vservo.vs import (
    AdaptiveGain,
    ApproachGain,
    BroydenConfig,
    CycleRecord,
    Measurement,
    ServoOutcome,
    ServoResult,
    back_project_ray,
    estimate_projection,
    optical_axis,
    plane_servo_task,
    run_servo,
    stereo_point_task,
    triangulate,
)

log = logging.getLogger("vservo.controller")

SAMPLE_GRIDS = {8: None, 45: (3, 5, 3), 225: (5, 9, 5)}
"""8 = the cuboid's corners (as in the paper); 45 and 225 equidistant grids."""


def _int(params: Params, name: str, default: int, lo: int, hi: int) -> int:
    v = params.get(name, default)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ServoError(f"parameter {name} must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def _float(params: Params, name: str, default: float, lo: float, hi: float) -> float:
    v = params.get(name, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= float(v) <= hi:
        raise ServoError(f"parameter {name} must be a number in [{lo}, {hi}], got {v!r}")
    return float(v)


def sample_places(params: Params) -> np.ndarray:
    """(N, 3) stopping places: ``samples`` = 8, 45, 225, or a grid ``nx``, ``ny``, ``nz``."""
    if any(k in params for k in ("nx", "ny", "nz")):
        n = [_int(params, k, 3, 1, 25) for k in ("nx", "ny", "nz")]
        return WORKING_SPACE.grid(*n)
    samples = params.get("samples", 45)
    if samples not in SAMPLE_GRIDS:
        raise ServoError(
            f"samples must be one of {sorted(SAMPLE_GRIDS)} (or give nx, ny, nz), got {samples!r}"
        )
    grid = SAMPLE_GRIDS[int(samples)]
    return WORKING_SPACE.corners() if grid is None else WORKING_SPACE.grid(*grid)


def _tip(f: Features, cam: int, min_conf: float) -> np.ndarray:
    p = f.get("hand_tip", cam)
    if p is None or not p.found:
        raise ServoError(f"hand tip not found in camera {cam}: {p.reason if p else 'no result'}")
    if p.confidence < min_conf:
        raise ServoError(
            f"hand tip in camera {cam} has confidence {p.confidence:.2f} < {min_conf:.2f}"
        )
    return np.array([p.x_px, p.y_px])


def _spot(f: Features, cam: int) -> np.ndarray:
    p = f.get("light_spot", cam)
    if p is None or not p.found:
        raise ServoError(f"light spot not found in camera {cam}: {p.reason if p else 'no result'}")
    return np.array([p.x_px, p.y_px])


def _publish_cycle(ctx: JobContext, task: str, rec: CycleRecord, p_base: np.ndarray) -> None:
    ctx.publish(
        ServoStatus(
            header=ctx.header(stage="control"),
            task=task,
            cycle=rec.cycle,
            q=[float(v) for v in rec.q],
            q_star=[float(v) for v in rec.q_star],
            control=[float(v) for v in rec.control],
            state=[float(v) for v in p_base],
            error_norm=float(rec.error_norm),
            message=f"|Q*-Q| = {rec.error_norm:.2f} px",
        )
    )


def _cycles_json(res: ServoResult) -> list[dict[str, Any]]:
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
        }
        for c in res.cycles
    ]


def axis_servo(
    ctx: JobContext,
    M: np.ndarray,
    cam: int,
    plane_x_m: float,
    s: float,
    eta: float,
    max_cycles: int,
    image_size: tuple[int, int],
) -> tuple[np.ndarray, ServoResult]:
    """Section 5: servo the hand tip to the image centre of camera ``cam`` on X = const."""
    name = f"axis_cam{cam}_x{plane_x_m:.3f}"
    arm = ArmStepper(ctx, name)
    start = np.array([plane_x_m, *WORKING_SPACE.centre_base_m[1:]])
    arm.move_to(start)
    task = plane_servo_task(
        M,
        plane_x_m,
        image_size=image_size,
        s=s,
        eta=eta,
        max_cycles=max_cycles,
        name=name,
        divergence_ratio=10.0,
    )

    def measure(_cycle: int) -> Measurement:
        f = arm.measure()
        return Measurement(
            q=_tip(f, cam, ctx.min_confidence), stamps={"capture_ns": float(f.capture_ns)}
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
        on_cycle=lambda r: _publish_cycle(ctx, name, r, arm.p_base_m),
    )
    if not res.converged:
        raise CalibrationError(
            f"optical-axis servo of camera {cam} on X = {plane_x_m:.3f} m failed: {res.reason}"
        )
    return arm.p_base_m.copy(), res


def sharp_view_scan(
    ctx: JobContext,
    M: np.ndarray,
    cam: int,
    axis_pt: np.ndarray,
    axis_dir: np.ndarray,
    image_size: tuple[int, int],
    half_range_m: float,
    steps: int,
    threshold: float,
) -> calib.SharpView:
    """Move the hand along the estimated axis and measure the sharpness at the tip."""
    arm = ArmStepper(ctx, f"sharp_cam{cam}")
    box = ARM_BOX
    offsets, values = [], []
    for t in np.linspace(-half_range_m, half_range_m, steps):
        p = axis_pt + t * axis_dir
        if not box.contains(p):
            continue
        arm.move_to(p)
        f = arm.measure(("hand_tip", "sharpness"))
        v = f.scalars.get(f"sharpness_{cam}")
        if v is None:
            continue
        offsets.append(float(t))
        values.append(float(v))
        ctx.status(
            f"sharp_cam{cam}",
            len(offsets),
            p.tolist(),
            [float(v)],
            message=f"offset {t * 1e3:+.0f} mm sharpness {v:.1f}",
        )
    if len(values) < 5:
        raise CalibrationError(
            f"field of sharp view of camera {cam}: only {len(values)}"
            " sharpness measurements along the axis (hand tip lost?)"
        )
    vals = np.array(values)
    offs = np.array(offsets)
    peak = int(np.argmax(vals))
    limit = threshold * vals[peak]
    # Walk outwards from the peak to where sharpness falls below the limit (interpolated).
    near, near_b = offs[0], False
    for i in range(peak, 0, -1):
        if vals[i - 1] < limit:
            near = offs[i - 1] + (limit - vals[i - 1]) / (vals[i] - vals[i - 1]) * (
                offs[i] - offs[i - 1]
            )
            near_b = True
            break
    far, far_b = offs[-1], False
    for i in range(peak, len(vals) - 1):
        if vals[i + 1] < limit:
            far = offs[i] + (vals[i] - limit) / (vals[i] - vals[i + 1]) * (offs[i + 1] - offs[i])
            far_b = True
            break
    w, h = image_size
    corners_px = [(0.0, 0.0), (w - 1.0, 0.0), (w - 1.0, h - 1.0), (0.0, h - 1.0)]

    def rect(t: float) -> list[list[float]]:
        # Image corners back-projected (through M) onto the plane normal to the axis.
        c0 = axis_pt + t * axis_dir
        out = []
        for px in corners_px:
            ray = back_project_ray(M, np.array(px))
            denom = float(np.dot(ray.direction, axis_dir))
            lam = float(np.dot(c0 - ray.point, axis_dir)) / denom
            out.append((ray.point + lam * ray.direction).tolist())
        return out

    return calib.SharpView(
        reference_base_m=axis_pt.tolist(),
        direction_base=axis_dir.tolist(),
        near_offset_m=float(near),
        far_offset_m=float(far),
        near_corners_base_m=rect(float(near)),
        far_corners_base_m=rect(float(far)),
        sharpness_threshold=float(threshold),
        profile_offset_m=offsets,
        profile_sharpness=values,
        near_bounded=near_b,
        far_bounded=far_b,
    )


def job_calibrate(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """Projection matrices, optical axes, fields of sharp view; saved to the calibration file."""
    t0 = time.monotonic()
    places = sample_places(params)
    path = str(params.get("output", ctx.calibration_path or calib.DEFAULT_PATH))
    x1 = _float(params, "x1", WORKING_SPACE.hi[0] - 0.02, WORKING_SPACE.lo[0], WORKING_SPACE.hi[0])
    x2 = _float(params, "x2", WORKING_SPACE.lo[0] + 0.02, WORKING_SPACE.lo[0], WORKING_SPACE.hi[0])
    if abs(x1 - x2) < 0.05:
        raise ServoError(f"planes X1 = {x1} and X2 = {x2} must be at least 50 mm apart")
    s = _float(params, "axis_s", 0.9, 0.05, 1.5)
    eta = _float(params, "axis_eta", 0.3, 0.01, 10.0)
    max_cycles = _int(params, "axis_max_cycles", 25, 1, 200)
    do_axes = bool(params.get("axes", True))
    do_sharp = bool(params.get("sharp_view", True)) and do_axes
    head = ctx.client.head_state()
    # The image centre (axis servo) and corners (sharp view) depend on the cameras' size.
    first = ctx.client.capture()
    image_size = (first.left.width, first.left.height)

    samples = collect_samples(ctx, places, "calibrate")
    usable = [s_ for s_ in samples if s_.usable]
    rejected_places = [
        [
            s_.index,
            f"left: {s_.left['reason']}"
            if not s_.left["found"]
            else f"right: {s_.right['reason']}",
        ]
        for s_ in samples
        if not s_.usable
    ]
    for idx, why in rejected_places:
        log.warning("calibration sample %d not used: %s", idx, why)
    if len(usable) < 6:
        raise CalibrationError(
            f"only {len(usable)} of {len(samples)} places gave the hand tip"
            " in both images; need at least 6"
        )
    P = np.array([s_.p_tip_base_m for s_ in usable])
    cams = []
    residuals = np.full((len(usable), 2), np.nan)
    for cam, side in enumerate(("left", "right")):
        p = np.array([[s_.__dict__[side]["x_px"], s_.__dict__[side]["y_px"]] for s_ in usable])
        dlt = estimate_projection(P, p)
        residuals[:, cam] = dlt.residuals_px
        for i, why in dlt.rejected:
            log.warning("camera %s: sample %d rejected as outlier: %s", side, usable[i].index, why)
        cams.append(
            calib.CameraCalibration(
                name=side,
                M=dlt.M.tolist(),
                rms_px=float(dlt.rms_px),
                max_px=float(dlt.max_px),
                n_used=int(dlt.n_used),
                rejected=[[usable[i].index, why] for i, why in dlt.rejected] + rejected_places,
            )
        )
        log.info(
            "M%d: %d samples, reprojection RMS %.3f px, max %.3f px",
            cam + 1,
            dlt.n_used,
            dlt.rms_px,
            dlt.max_px,
        )
    if do_axes:
        for cam, cc in enumerate(cams):
            M = cc.matrix
            p1, r1 = axis_servo(ctx, M, cam, x1, s, eta, max_cycles, image_size)
            p2, r2 = axis_servo(ctx, M, cam, x2, s, eta, max_cycles, image_size)
            line = optical_axis(p1, p2)
            cc.axis = calib.AxisEstimate(
                p1_base_m=p1.tolist(),
                p2_base_m=p2.tolist(),
                point_base_m=line.point.tolist(),
                direction_base=line.direction.tolist(),
                cycles=[len(r1.cycles), len(r2.cycles)],
                final_error_px=[r1.final_error, r2.final_error],
            )
            log.info(
                "camera %d optical axis through %s direction %s (%d + %d cycles)",
                cam,
                np.round(line.point, 4).tolist(),
                np.round(line.direction, 4).tolist(),
                len(r1.cycles),
                len(r2.cycles),
            )
    if do_sharp:
        for cam, cc in enumerate(cams):
            assert cc.axis is not None
            d = np.array(cc.axis.direction_base)
            mid = 0.5 * (np.array(cc.axis.p1_base_m) + np.array(cc.axis.p2_base_m))
            cc.sharp_view = sharp_view_scan(
                ctx,
                cc.matrix,
                cam,
                mid,
                d,
                image_size,
                half_range_m=_float(params, "sharp_half_range_m", 0.16, 0.02, 0.5),
                steps=_int(params, "sharp_steps", 17, 5, 101),
                threshold=_float(params, "sharp_threshold", 0.95, 0.05, 0.999),
            )
    result = calib.Calibration(
        cameras=cams,
        head={k: getattr(head, k) for k in head.__struct_fields__},
        samples=len(samples),
        samples_used=len(usable),
        cell=ctx.client.keys.cell,
        image_size=list(image_size),
    )
    result.head = {k: (list(v) if isinstance(v, tuple) else v) for k, v in result.head.items()}
    saved = result.save(path)
    ctx.announce(
        Calibrated(
            header=ctx.header(stage="controller"),
            path=os.path.abspath(saved),
            cameras=[
                CalibratedCamera(
                    name=c.name,
                    M=[float(v) for v in np.ravel(c.M)],
                    rms_px=c.rms_px,
                    axis_p1_base_m=None if c.axis is None else tuple(c.axis.p1_base_m),  # type: ignore[arg-type]
                    axis_p2_base_m=None if c.axis is None else tuple(c.axis.p2_base_m),  # type: ignore[arg-type]
                )
                for c in cams
            ],
            samples_base_m=[tuple(float(v) for v in row) for row in P],  # type: ignore[misc]
            residuals_px=[tuple(float(v) for v in row) for row in residuals],  # type: ignore[misc]
        )
    )  # type: ignore[misc]
    elapsed = time.monotonic() - t0
    _write(ctx, "calibration_samples.json", {"samples": [asdict(s_) for s_ in samples]})
    _write(ctx, "calibration.json", result.to_json())
    ctx.status("calibrate", len(samples), [], [], message=f"saved {saved}", done=True)
    summary: Params = {
        "samples": len(samples),
        "used": len(usable),
        "rms_px_left": round(cams[0].rms_px, 4),
        "rms_px_right": round(cams[1].rms_px, 4),
        "elapsed_s": round(elapsed, 1),
        "path": saved,
    }
    return saved, summary


def _bool(params: Params, name: str, default: bool) -> bool:
    v = params.get(name, default)
    if not isinstance(v, bool):
        raise ServoError(f"parameter {name} must be true or false, got {v!r}")
    return v


ADAPTIVE_LAWS = ("visp", "approach")


def servo_options(params: Params, s: float) -> tuple[BroydenConfig | None, AdaptiveGain | None]:
    """The servo's options beyond the paper, from job parameters (off by default).

    ``broyden``: Broyden's rank-one update of the stacked Jacobian from each cycle's motion
    (``broyden_min_step_m``, 2 mm: smaller motions are not learned from, since near the
    goal detection noise and bias are a large part of their image motion;
    ``broyden_max_condition_growth``: the conditioning guard).
    ``adaptive``: an adaptive servo factor, ``s`` at one end and ``adaptive_gain`` (0.9) at
    the other, halfway at ``adaptive_half_px`` of ``||Q* - Q||``. ``adaptive_law`` =
    ``visp`` (ViSP's law: ``s`` far from the goal, where the start place's Jacobian is the
    poorest model of the path, rising to 0.9 near it) or ``approach`` (:class:`ApproachGain`:
    0.9 far, falling to ``s`` near the goal).
    """
    broyden = None
    if _bool(params, "broyden", False):
        broyden = BroydenConfig(
            alpha=_float(params, "broyden_alpha", 1.0, 0.01, 1.0),
            min_step=_float(params, "broyden_min_step_m", 2e-3, 0.0, 0.05),
            max_condition_growth=_float(params, "broyden_max_condition_growth", 100.0, 1.0, 1e6),
        )
    adaptive: AdaptiveGain | None = None
    if _bool(params, "adaptive", False):
        law = params.get("adaptive_law", "visp")
        if law not in ADAPTIVE_LAWS:
            raise ServoError(f"adaptive_law must be one of {ADAPTIVE_LAWS}, got {law!r}")
        other = max(s, _float(params, "adaptive_gain", 0.9, 0.01, 2.0))
        half = _float(params, "adaptive_half_px", 15.0, 0.1, 1000.0)
        # Halfway between the two factors at x = half: exp(-slope x / |a|) = 1/2.
        slope = (other - s) * math.log(2.0) / half
        if law == "visp":
            adaptive = AdaptiveGain(
                gain_at_zero=other, gain_at_infinity=s, slope_at_zero=slope, max_gain=other
            )
        else:
            adaptive = ApproachGain(
                gain_at_zero=s, gain_at_infinity=other, slope_at_zero=slope, max_gain=other
            )
    return broyden, adaptive


def _settle_here(ctx: JobContext, arm: ArmStepper) -> None:
    """Start a servo from a settled, freshly reported state.

    The streamed arm state can be a few tens of ms old, which at full simulation speed is
    centimetres of the motion that brought the hand here; the first step would then be
    relative to the wrong place, and the first frame could predate the motion's end. A
    zero relative move answers with the settled state and its stamp.
    """
    reply = ctx.client.move_by((0.0, 0.0, 0.0))
    if reply.arm is None or reply.done_ns == 0:
        raise ServoError("the arm gave no settled state")
    arm.done_ns = reply.done_ns
    arm.p_base_m = np.array(reply.arm.p_tip_base_m)


def job_servo_spot(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """Section 10: servo the hand tip onto the light spot with the stacked Jacobian.

    Parameters: ``calibration`` (file), ``goal_each_cycle`` (Q* measured in every frame
    rather than once at the start), ``s``, ``eta`` (px, on ``||Q* - Q||``), ``eta_mm``
    (> 0: also stop once ``||J^+ (Q* - Q)||``, the distance left by the Jacobian's account,
    is below it: status "stopped", a success; with ``stall_ratio`` r > 0 only once the image
    error has also stopped falling, ``||Q*-Q||_t > r ||Q*-Q||_t-1``), ``max_cycles``;
    ``fixed_cycles`` = N > 0 runs exactly N cycles whatever the error (as the paper's
    Table 1: 11), which is then the job's success; ``broyden``, ``adaptive`` (see
    :func:`servo_options`). The job never looks at the world: its only stop criteria
    are image ones; an experiment judges the cycles from their stamps. Every cycle's
    arm-reported hand tip, Q, Q*, control, gain and stamps go to ``servo_spot.json``, also
    when the servo fails (then the job answers with the cause).
    """
    path = str(params.get("calibration", ctx.calibration_path or calib.DEFAULT_PATH))
    cal = calib.load(path)
    s = _float(params, "s", 0.5, 0.01, 2.0)
    eta = _float(params, "eta", 0.3, 0.0, 50.0)
    max_cycles = _int(params, "max_cycles", 30, 1, 500)
    fixed = _int(params, "fixed_cycles", 0, 0, 500)
    eta_m = _float(params, "eta_mm", 0.0, 0.0, 100.0) * 1e-3
    stall = _float(params, "stall_ratio", 0.0, 0.0, 1.0)
    goal_each_cycle = _bool(params, "goal_each_cycle", False)
    broyden, adaptive = servo_options(params, s)
    if fixed:
        eta, eta_m, max_cycles = 0.0, 0.0, fixed
    head = ctx.client.head_state()
    moved = cal.head_moved(head)
    if moved:
        log.warning(
            "the head moved since calibration (%s): servoing on stale matrices", "; ".join(moved)
        )
    arm = ArmStepper(ctx, "servo_spot")
    _settle_here(ctx, arm)
    kinds = ("hand_tip", "light_spot") if goal_each_cycle else ("hand_tip",)
    f0 = arm.measure(("hand_tip", "light_spot"))
    q_star = np.concatenate([_spot(f0, 0), _spot(f0, 1)])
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

    goal_now = q_star
    goal_missed = 0

    def measure(cycle: int) -> Measurement:
        nonlocal goal_now, goal_missed
        f = f0 if cycle == 0 else arm.measure(kinds)
        q = np.concatenate([_tip(f, 0, ctx.min_confidence), _tip(f, 1, ctx.min_confidence)])
        conf = min(
            (p.confidence for p in f.points if p.kind == "hand_tip"), default=float("nan")
        )
        if goal_each_cycle and cycle > 0:
            # Q* from the same frame as Q (Section 8: both in every stereo image): a spot
            # partly hidden by the arm at the start then misleads one cycle, not the run.
            # A spot not seen in this frame keeps the last one seen.
            try:
                goal_now = np.concatenate([_spot(f, 0), _spot(f, 1)])
            except ServoError as exc:
                goal_missed += 1
                log.info("cycle %d: %s; keeping the last goal measurement", cycle, exc)
        return Measurement(
            q=q,
            q_star=goal_now,
            stamps={"capture_ns": float(f.capture_ns), "done_ns": float(arm.done_ns)},
            confidence=conf,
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
        errors.append(rec.error_norm)
        if not (eta_m > 0.0 and rec.applied):
            return False
        if float(np.linalg.norm(rec.control)) >= eta_m * rec.gain:
            return False
        return stall <= 0.0 or (len(errors) > 1 and errors[-1] > stall * errors[-2])

    res = run_servo(
        task,
        measure,
        actuate,
        arm.p_base_m,
        on_cycle=lambda r: _publish_cycle(ctx, "servo_spot", r, arm.p_base_m),
        stop_when=near_enough,
    )
    ok = res.ok or (bool(fixed) and res.status is ServoOutcome.MAX_CYCLES)
    out = _write(
        ctx,
        "servo_spot.json",
        {
            "ok": ok,
            "converged": res.converged,
            "status": str(res.status),
            "reason": res.reason,
            "final_p_tip_base_m": arm.p_base_m.tolist(),
            "final_done_ns": arm.done_ns,
            "q_star": q_star.tolist(),
            "q_star_capture_ns": f0.capture_ns,
            "goal_each_cycle": goal_each_cycle,
            "goal_missed_cycles": goal_missed,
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
            "cycles": _cycles_json(res),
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


def job_look_and_move(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """Section 10's "ultimate look-and-move" baseline: one look, one move, no feedback.

    The light spot is detected in both images, triangulated with the calibrated M1, M2
    (stale if the head moved since) and the hand is sent there in one step. The job
    reports the triangulated goal and the arm's reached place; how far that is from the
    real goal is for an experiment to judge. A goal outside the arm's box is refused by the
    arm driver: then the job fails with that cause (the triangulated goal is still written).
    """
    path = str(params.get("calibration", ctx.calibration_path or calib.DEFAULT_PATH))
    cal = calib.load(path)
    head = ctx.client.head_state()
    moved = cal.head_moved(head)
    arm = ArmStepper(ctx, "look_and_move")
    _settle_here(ctx, arm)
    f0 = arm.measure(("hand_tip", "light_spot"))
    spots = np.array([_spot(f0, 0), _spot(f0, 1)])
    goal = triangulate([cal.M1, cal.M2], spots)
    record: dict[str, Any] = {
        "ok": False,
        "spot_px": spots.tolist(),
        "spot_capture_ns": f0.capture_ns,
        "goal_base_m": goal.tolist(),
        "start_p_tip_base_m": arm.p_base_m.tolist(),
        "head_moved": moved,
        "reason": "",
    }
    try:
        arm.move_to(goal)
    except (CommandRejected, ServoError) as exc:
        record["reason"] = f"move to the triangulated goal refused: {exc}"
        _write(ctx, "look_and_move.json", record)
        raise ServoError(str(record["reason"])) from None
    record.update(ok=True, final_p_tip_base_m=arm.p_base_m.tolist(), final_done_ns=arm.done_ns)
    out = _write(ctx, "look_and_move.json", record)
    ctx.status("look_and_move", 1, arm.p_base_m.tolist(), [], done=True, message="moved")
    return out, {
        "goal_x_m": float(goal[0]),
        "goal_y_m": float(goal[1]),
        "goal_z_m": float(goal[2]),
    }


JOBS["calibrate"] = job_calibrate
JOBS["servo_spot"] = job_servo_spot
JOBS["look_and_move"] = job_look_and_move
