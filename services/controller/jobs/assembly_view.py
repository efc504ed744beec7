"""The assembly view (Section 8): the head on the board, and its own projection matrices.

The stereo servo needs both cameras on the board and the held peg, and Jacobians of the
cameras as they then are. The head turns, tilts and zooms for the board
(:data:`vservo.cell.BOARD_VIEW`), where the calibration of Section 4 does not hold; so
the view gets its own M1, M2 the way Section 4 makes them -- the hand tip (fingers down)
stopped at places over the board (:data:`vservo.cell.ASSEMBLY_SPACE`), detected in both
images, the DLT -- saved beside the stereo calibration (``assembly_calibration.json``,
the same format, its ``notes`` naming the calibration it was made with). No optical axes
or sharp-view scan: the servo needs the matrices only.

The ``calibrate_assembly`` job makes it; :func:`ensure_assembly_calibration` loads it, or
makes it first when it is missing or belongs to another calibration.
"""

from __future__ import annotations

import logging
import os
import time

from protocol.messages import CommandReply, HeadState
from services.controller.jobs.calibrate import fit_cameras
from services.controller.jobs.context import JobContext
from services.controller.jobs.sampling import collect_samples
from services.controller.jobs.viewing import restore_head
from vservo import calib
from vservo.cell import ASSEMBLY_SPACE, FINGERS_DOWN_QUAT
from vservo.cell.board import BOARD_VIEW
from vservo.errors import CalibrationError

__all__ = ["ASSEMBLY_CALIBRATION", "GRID", "assembly_calibration_path", "board_view",
           "calibrate_view", "ensure_assembly_calibration"]  # fmt: skip

log = logging.getLogger("vservo.controller")

ASSEMBLY_CALIBRATION = "assembly_calibration.json"
_FOR = "assembly view of the calibration created "


def assembly_calibration_path(calibration_path: str) -> str:
    return os.path.join(os.path.dirname(os.path.abspath(calibration_path)), ASSEMBLY_CALIBRATION)


def board_view(ctx: JobContext, head0: HeadState) -> CommandReply:
    """Both cameras on the board: the calibration's head turned by the view's offsets,
    zoomed and focused for it; waits until the head has settled."""
    bv = BOARD_VIEW
    return ctx.client.head(pan_rad=head0.pan_rad + bv.pan_offset_rad,
                           tilt_rad=head0.tilt_rad + bv.tilt_offset_rad,
                           vergence_rad=head0.vergence_rad,
                           focal_length_m=(bv.focal_length_m, bv.focal_length_m),
                           focus_distance_m=(bv.focus_distance_m, bv.focus_distance_m))  # fmt: skip


GRID = (2, 3, 2)
"""Places over the board (x towards the cameras, y along the plate, z): 12, each corner of
the volume and the middle of its long edges -- the DLT's 11 unknowns with room for a place
or two where the hand tip is not found."""


def calibrate_view(
    ctx: JobContext, cal: calib.Calibration, path: str, grid: tuple[int, int, int] = GRID
) -> tuple[calib.Calibration, float]:
    """M1, M2 of the assembly view by the DLT (module docstring), saved to ``path``; the
    head is put back as ``cal`` has it. Returns the calibration and its wall time (s)."""
    t0 = time.monotonic()
    head0 = cal.head_state()
    places = calib.grid_places(ASSEMBLY_SPACE, *grid)
    c = ctx.client
    try:
        board_view(ctx, head0)
        # down onto the first place from above: the park pose is over the board
        first = places[0].copy()
        first[2] = ASSEMBLY_SPACE.hi[2]
        c.move_to(first, FINGERS_DOWN_QUAT)
        got = collect_samples(ctx, places, "calibrate_assembly")
        cams, P, _ = fit_cameras(got)
        head = c.head_state()
    finally:
        restore_head(ctx, head0)
    out = calib.Calibration(
        cameras=cams,
        head={k: (list(v) if isinstance(v, tuple) else v)
              for k, v in ((k, getattr(head, k)) for k in head.__struct_fields__)},
        samples=len(got), samples_used=len(P), cell=c.keys.cell,
        image_size=list(cal.image_size), notes=[_FOR + cal.created],
    )  # fmt: skip
    out.save(path)
    wall = time.monotonic() - t0
    log.info("assembly view calibrated: %d of %d places, RMS %.3f / %.3f px, %.1f s", len(P),
             len(got), cams[0].rms_px, cams[1].rms_px, wall)  # fmt: skip
    return out, wall


def ensure_assembly_calibration(ctx: JobContext, cal: calib.Calibration, cal_path: str,
                                renew: bool = False) -> tuple[calib.Calibration, bool]:  # fmt: skip
    """The assembly view's calibration of ``cal`` (made now when missing, made for another
    calibration, or ``renew``); True when it was made now."""
    path = assembly_calibration_path(cal_path)
    if not renew and os.path.exists(path):
        try:
            acal = calib.load(path)
        except CalibrationError as exc:
            log.warning("assembly calibration %s unusable (%s): making it again", path, exc)
        else:
            if _FOR + cal.created in acal.notes:
                return acal, False
    acal, _ = calibrate_view(ctx, cal, path)
    return acal, True
