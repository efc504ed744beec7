"""The ``calibrate`` job: the calibration phase by servoing (Sections 4 and 5).

The hand stops on equidistant places of the working space (:mod:`vservo.calib.places`);
the arm's own hand-tip positions and the tips detected in both images give M1 and M2 by the
DLT (:func:`vservo.vs.estimate_projection`); then, per camera, the optical axis by servoing
on two planes (:mod:`.axis`); then the field of sharp view along it (:mod:`.sharp_view`).
Before the first sample, the features service acquires the finger-tip templates at the
first place that shows the hand tip in both images (:mod:`.templates`; not fatal).
The result goes to the calibration file only when everything succeeded; on any failure the
arm is stopped (by the service), the previous file stays as it was and the job answers
with the cause.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import asdict

import numpy as np

from protocol.messages import Calibrated, CalibratedCamera
from services.controller.jobs.axis import AxisSettings, estimate_axis
from services.controller.jobs.context import JobContext, TipSample
from services.controller.jobs.params import (
    Params,
    bool_param,
    choice_param,
    grid_param,
    str_param,
)
from services.controller.jobs.sampling import collect_samples
from services.controller.jobs.sharp_view import ScanSettings, sharp_view_scan
from services.controller.jobs.templates import acquire_at_first_place, not_asked
from vservo import calib
from vservo.cell import WORKING_SPACE
from vservo.errors import CalibrationError
from vservo.vs import estimate_projection

__all__ = ["MIN_USABLE", "calibration_places", "fit_cameras", "job_calibrate"]

log = logging.getLogger("vservo.controller")

MIN_USABLE = 6
"""The DLT's 11 unknowns need at least 6 points seen in both images."""


def calibration_places(params: Params) -> np.ndarray:
    """(N, 3) stopping places: ``samples`` = 8, 45, 225, or a grid ``nx``, ``ny``, ``nz``
    (each 1..25, default 3)."""
    if any(k in params for k in ("nx", "ny", "nz")):
        return calib.grid_places(WORKING_SPACE, *grid_param(params, (3, 3, 3), calib.GRID_MAX))
    samples = choice_param(
        params, "samples", 45, sorted(calib.SAMPLE_GRIDS), hint=" (or give nx, ny, nz)"
    )
    return calib.sample_places(WORKING_SPACE, samples)


def fit_cameras(
    samples: list[TipSample],
) -> tuple[list[calib.CameraCalibration], np.ndarray, np.ndarray]:
    """M1, M2 by the DLT from the usable samples: the cameras, the places (N, 3) used and
    the residuals (N, 2) px per camera."""
    usable = [s for s in samples if s.usable]
    rejected_places = [
        [
            s.index,
            f"left: {s.left['reason']}" if not s.left["found"] else f"right: {s.right['reason']}",
        ]
        for s in samples
        if not s.usable
    ]
    for idx, why in rejected_places:
        log.warning("calibration sample %d not used: %s", idx, why)
    if len(usable) < MIN_USABLE:
        raise CalibrationError(
            f"only {len(usable)} of {len(samples)} places gave the hand tip"
            f" in both images; need at least {MIN_USABLE}"
        )
    P = np.array([s.p_tip_base_m for s in usable])
    cams = []
    residuals = np.full((len(usable), 2), np.nan)
    for cam, side in enumerate(("left", "right")):
        p = np.array([[s.side(cam)["x_px"], s.side(cam)["y_px"]] for s in usable])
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
    return cams, P, residuals


def _announce(
    ctx: JobContext,
    path: str,
    cams: list[calib.CameraCalibration],
    P: np.ndarray,
    residuals: np.ndarray,
) -> None:
    """Publish the saved calibration (:class:`Calibrated`) for recorders and viewers."""
    ctx.announce(
        Calibrated(
            header=ctx.header(stage="controller"),
            path=os.path.abspath(path),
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
    )


def job_calibrate(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """Projection matrices, optical axes, fields of sharp view; saved to the calibration file.

    Parameters: ``samples`` (8, 45, 225) or ``nx``, ``ny``, ``nz``; ``output`` (the file;
    default the controller's); the axis servo's (:meth:`AxisSettings.from_params`);
    ``axes`` and ``sharp_view`` (true; false skips that step, and no axes means no sharp
    view); the scan's (:meth:`ScanSettings.from_params`); ``acquire_templates`` (true:
    the finger-tip templates from the first place showing the hand tip; the summary's
    ``templates`` says whether they were acquired or the drawn ones kept, and why).
    """
    t0 = time.monotonic()
    places = calibration_places(params)
    path = str_param(params, "output", ctx.calibration_path or calib.DEFAULT_PATH)
    axis_settings = AxisSettings.from_params(params)
    do_axes = bool_param(params, "axes", True)
    do_sharp = bool_param(params, "sharp_view", True) and do_axes
    scan = ScanSettings.from_params(params) if do_sharp else None
    do_templates = bool_param(params, "acquire_templates", True)
    head = ctx.client.head_state()
    # The image centre (axis servo) and corners (sharp view) depend on the cameras' size.
    first = ctx.client.capture()
    image_size = (first.left.width, first.left.height)

    templates = acquire_at_first_place(ctx, places) if do_templates else not_asked()
    samples = collect_samples(ctx, places, "calibrate")
    cams, P, residuals = fit_cameras(samples)
    if do_axes:
        for cam, cc in enumerate(cams):
            cc.axis = estimate_axis(ctx, cc.matrix, cam, axis_settings, image_size)
    if scan is not None:
        for cam, cc in enumerate(cams):
            assert cc.axis is not None
            d = np.array(cc.axis.direction_base)
            mid = 0.5 * (np.array(cc.axis.p1_base_m) + np.array(cc.axis.p2_base_m))
            cc.sharp_view = sharp_view_scan(ctx, cc.matrix, cam, mid, d, image_size, scan)
    result = calib.Calibration(
        cameras=cams,
        head={
            k: (list(v) if isinstance(v, tuple) else v)
            for k, v in ((k, getattr(head, k)) for k in head.__struct_fields__)
        },
        samples=len(samples),
        samples_used=len(P),
        cell=ctx.client.keys.cell,
        image_size=list(image_size),
    )
    saved = result.save(path)
    _announce(ctx, saved, cams, P, residuals)
    elapsed = time.monotonic() - t0
    ctx.write_json("calibration_samples.json", {"samples": [asdict(s) for s in samples]})
    ctx.write_json("calibration.json", result.to_json())
    ctx.status("calibrate", len(samples), [], [], message=f"saved {saved}", done=True)
    summary: Params = {
        "samples": len(samples),
        "used": len(P),
        "rms_px_left": round(cams[0].rms_px, 4),
        "rms_px_right": round(cams[1].rms_px, 4),
        "elapsed_s": round(elapsed, 1),
        "path": saved,
        "templates": templates,
    }
    return saved, summary
