"""The ``calibrate_assembly`` job: the assembly view's own M1, M2 (Section 8), from the
hand tip at places over the board (:mod:`.assembly_view`)."""

from __future__ import annotations

import os

from services.controller.jobs.assembly_view import GRID, assembly_calibration_path, calibrate_view
from services.controller.jobs.context import JobContext
from services.controller.jobs.params import Params, bool_param, grid_param, str_param
from vservo import calib

__all__ = ["job_calibrate_assembly"]


def job_calibrate_assembly(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """The assembly view's M1, M2 (module docstring).

    Parameters: ``calibration`` (the stereo calibration it belongs to; default the
    controller's), ``nx``, ``ny``, ``nz`` (the grid of places over the board, default
    2, 3, 2), ``renew`` (default true: make it even when one exists)."""
    cal_path = str_param(params, "calibration", ctx.calibration_path or calib.DEFAULT_PATH)
    cal = calib.load(cal_path)
    grid = grid_param(params, GRID, calib.GRID_MAX)
    path = assembly_calibration_path(cal_path)
    if not bool_param(params, "renew", True) and os.path.exists(path):
        acal, wall = calib.load(path), 0.0
    else:
        acal, wall = calibrate_view(ctx, cal, path, grid)
    ctx.status("calibrate_assembly", acal.samples, [], [], message=f"saved {path}", done=True)
    return path, {"samples": acal.samples, "used": acal.samples_used,
                  "rms_px_left": round(acal.cameras[0].rms_px, 4),
                  "rms_px_right": round(acal.cameras[1].rms_px, 4),
                  "elapsed_s": round(wall, 1), "path": path}  # fmt: skip
