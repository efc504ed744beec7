"""The ``calibrate_overhead`` job: the overhead camera's image <-> table mapping, by the arm
(issue 11; Section 6's "simple camera calibration", made like Section 4's).

The gripper's calibration marker is shown above an ``nx`` x ``ny`` grid of the objects
area with the hand tip at each of two heights above the table (the DLT needs points off
one plane), the fingers down, the hand turned about the vertical so that the marker stands
across the forearm's line (from above the forearm hides the palm); of the two sides (left
or right of the forearm) the one with the hand tip farther inside the objects area first,
the other when the marker is not seen (:func:`stop_poses`). Per stop the features service finds the
marker in an overhead frame captured after the move; its centre in the base frame comes
from the arm's *reported* pose and the gripper's data sheet (:data:`vservo.cell.MARKER`).
The pairs give the overhead camera's M by the DLT, and the table's homography from it
(:mod:`vservo.calib.overhead`), saved beside the stereo calibration (atomically: a failure
leaves the previous file). The arm ends where it started, in its starting orientation.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np

from services.controller.jobs.context import JobContext
from services.controller.jobs.params import Params, float_param, int_param, str_param
from vservo import calib
from vservo.calib.overhead import default_path, estimate_overhead
from vservo.cell import HANDLING_BOX, MARKER, OBJECTS_AREA
from vservo.cell.handling import quat_matrix, yaw_quat
from vservo.errors import CalibrationError, ServoError
from vservo.runtime.client import CommandRejected

__all__ = ["DEFAULT_HEIGHTS_M", "MIN_SAMPLES", "job_calibrate_overhead", "marker_pose"]

log = logging.getLogger("vservo.controller")

DEFAULT_HEIGHTS_M = (0.12, 0.24)
"""Hand-tip heights above the table: above the tallest object (60 mm) with room."""
MIN_SAMPLES = 8
MARGIN_M = 0.02
"""The marker's predicted place must be this far inside the objects area."""


def marker_pose(
    p_tip: np.ndarray, quat_down: np.ndarray, side: int
) -> tuple[np.ndarray, np.ndarray]:
    """(quaternion, marker centre) for the hand tip at ``p_tip`` (3,) with the marker across
    the forearm on ``side`` (+1 / -1), turned from the fingers-down ``quat_down`` (4,)."""
    want = MARKER.yaw_beside_forearm(p_tip, side)
    x_now = quat_matrix(quat_down)[:, 0]
    q = yaw_quat(quat_down, want - math.atan2(float(x_now[1]), float(x_now[0])))
    return q, MARKER.centre_base_m(p_tip, q)


def stop_poses(
    marker_xy_m: np.ndarray, z_tip_m: float, quat_down: np.ndarray
) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """The ways to show the marker above ``marker_xy_m`` (2,) with the hand tip at height
    ``z_tip_m``: (side, hand tip (3,), quaternion (4,), marker centre (3,)) for each side
    whose hand tip the arm driver accepts (:data:`HANDLING_BOX`), the tip farther inside
    the objects area first."""
    out = []
    for side in (+1, -1):
        tip = MARKER.tip_for(marker_xy_m, side, z_tip_m)
        if HANDLING_BOX.contains(tip):
            q, centre = marker_pose(tip, quat_down, side)
            out.append((side, tip, q, centre))
    out.sort(key=lambda s: -OBJECTS_AREA.inside_m(s[1]))
    return out


def job_calibrate_overhead(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """The overhead camera's M and table homography; saved beside the stereo calibration.

    Parameters: ``nx``, ``ny`` (grid over the objects area, 2..8, default 3 x 3),
    ``shrink`` (the grid's share of the area, default 0.6), ``low_mm`` / ``high_mm``
    (the hand-tip heights, default 120 / 240: two layers), ``output`` (default
    ``overhead_calibration.json`` beside the controller's calibration file).
    """
    t0 = time.monotonic()
    nx = int_param(params, "nx", 3, 2, 8)
    ny = int_param(params, "ny", 3, 2, 8)
    shrink = float_param(params, "shrink", 0.6, 0.1, 1.0)
    low, high = (1e3 * h for h in DEFAULT_HEIGHTS_M)
    heights = (float_param(params, "low_mm", low, 60.0, 350.0) * 1e-3,
               float_param(params, "high_mm", high, 60.0, 350.0) * 1e-3)  # fmt: skip
    if abs(heights[1] - heights[0]) < 0.05:
        raise CalibrationError("low_mm and high_mm must differ by >= 50 mm: the DLT needs "
                               "points off one plane")  # fmt: skip
    path = str_param(params, "output", default_path(ctx.calibration_path or calib.DEFAULT_PATH))
    start = ctx.client.arm_state()
    quat_down = np.asarray(start.quat_tip_base, float)
    z0 = OBJECTS_AREA.table_z_base_m
    P: list[list[float]] = []
    uv: list[list[float]] = []
    misses: list[str] = []
    stops = [(xy, h) for h in heights for xy in OBJECTS_AREA.grid_xy(nx, ny, shrink)]
    for i, (xy, h) in enumerate(stops):
        poses = stop_poses(xy, z0 + h, quat_down)
        why = [] if poses else ["the arm driver accepts the hand tip on neither side"]
        for side, p_tip, q, _ in poses:
            try:
                reply = _move(ctx, p_tip, q, quat_down)
            except CommandRejected as exc:
                why.append(f"side {side:+d}: {exc}")
                continue
            if reply.done_ns == 0 or reply.arm is None:
                raise ServoError(f"stop {i}: the arm gave no settled state")
            seen = ctx.client.overhead(reply.done_ns, kinds=("marker",))
            m = seen.marker
            if m is None or not m.found:
                why.append(f"side {side:+d}: {m.reason if m else 'no answer'}")
                continue
            centre = MARKER.centre_base_m(np.array(reply.arm.p_tip_base_m),
                                          np.array(reply.arm.quat_tip_base))  # fmt: skip
            P.append(centre.tolist())
            uv.append([m.x_px, m.y_px])
            ctx.status("calibrate_overhead", i, list(reply.arm.p_tip_base_m), [m.x_px, m.y_px],
                       message=f"marker at ({m.x_px:.1f}, {m.y_px:.1f}) px")  # fmt: skip
            break
        else:
            misses.append(f"stop {i} (marker over {np.round(xy, 3).tolist()}): " + "; ".join(why))
            log.warning("calibrate_overhead: no marker at %s", misses[-1])
    ctx.client.move_to(np.array(start.p_tip_base_m), quat_down.tolist())
    if len(P) < MIN_SAMPLES:
        raise CalibrationError(
            f"the marker was seen at {len(P)} of {len(stops)} stops, at least {MIN_SAMPLES} "
            f"are needed: {'; '.join(misses[:4])}"
        )
    cal = estimate_overhead(np.array(P), np.array(uv), z0)
    saved = cal.save(path)
    ctx.write_json("overhead_calibration.json", cal.to_json() | {"misses": misses})
    ctx.status("calibrate_overhead", len(stops), [], [], message=f"saved {saved}", done=True)
    log.info("overhead calibration: %d samples, RMS %.3f px, saved %s", cal.n_samples,
             cal.rms_px, saved)  # fmt: skip
    return saved, {
        "stops": len(stops),
        "samples": len(P),
        "used": cal.n_samples,
        "rms_px": round(cal.rms_px, 4),
        "max_px": round(cal.max_px, 4),
        "missed": len(misses),
        "elapsed_s": round(time.monotonic() - t0, 1),
        "path": saved,
    }


def _move(ctx: JobContext, p_tip: np.ndarray, q: np.ndarray, quat_down: np.ndarray) -> Any:
    """Move there; if refused, untwist first (fingers down as at the start, same place):
    from the previous stop's turn the equivalent of the new one can lie at the wrist's
    joint limit (j6 +-270 deg), where the driver's IK stops short."""
    try:
        return ctx.client.move_to(p_tip, q.tolist())
    except CommandRejected:
        ctx.client.move_to(p_tip, quat_down.tolist())
        return ctx.client.move_to(p_tip, q.tolist())
