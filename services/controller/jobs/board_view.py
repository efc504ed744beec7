"""The board seen for the inspection (Section 7): the head turned and zoomed onto the board
(:data:`vservo.cell.board.BOARD_VIEW`), one frame's holes described by the features service,
the head put back. The calibration does not hold in that view; the holes are measured in
the plate's own frame (the fixture's known outline rectifies the image)."""

from __future__ import annotations

from typing import Any

from services.controller.jobs.context import JobContext
from services.controller.jobs.viewing import Viewer
from vservo.cell.board import BOARD_VIEW
from vservo.errors import InspectionError

__all__ = ["look_at_board"]


def look_at_board(ctx: JobContext, v: Viewer) -> list[dict[str, Any]]:
    """Every hole of the board as measured: ``index``, ``centre_plate_m``, ``centre_px``,
    ``mean_radius_m``, ``area_m2``, ``features`` (the AR descriptor), ``contour_px`` (in
    the rectified view), with the rectified view's ``m_per_px``. The head is put back."""
    h = v.head0
    bv = BOARD_VIEW
    c = ctx.client
    try:
        moved = c.head(pan_rad=h.pan_rad + bv.pan_offset_rad,
                       tilt_rad=h.tilt_rad + bv.tilt_offset_rad,
                       focal_length_m=(bv.focal_length_m, bv.focal_length_m),
                       focus_distance_m=(bv.focus_distance_m, bv.focus_distance_m))  # fmt: skip
        r = c.inspect("board", int(moved.done_ns), camera=v.spec.camera,
                      record_dir=v.images_dir)
    finally:
        v.restore_head()
    if not r.ok:
        raise InspectionError(f"the board's holes were not measured: {r.message}")
    return [{"index": hole.index, "centre_plate_m": list(hole.centre_plate_m),
             "centre_px": list(hole.centre_px), "mean_radius_m": hole.mean_radius_m,
             "area_m2": hole.area_m2, "features": list(hole.region.features),
             "extent_m": [v * r.m_per_px for v in hole.region.extent_px],
             "contour_px": hole.region.contour_px, "m_per_px": r.m_per_px}
            for hole in r.holes]  # fmt: skip
