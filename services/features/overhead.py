"""The features service's overhead measurements (Section 6): the gripper's calibration marker
and the object regions with their grasp lines, from one colour frame.

Pure: a :class:`ColourFrame` in, an :class:`OverheadFeatures` out; the service captures the
frame and answers the request (:meth:`FeaturesService.on_overhead`). The image analysis is
:mod:`vservo.vision`'s.
"""

from __future__ import annotations

import numpy as np

from protocol.messages import (
    ColourFrame,
    Header,
    OverheadFeatures,
    OverheadMarker,
    OverheadRegion,
)
from vservo.vision import ShapeError, VisionError, grasp_of_region, segment_overhead
from vservo.vision.markers import MarkerParams, find_marker
from vservo.vision.overhead import Region

__all__ = ["MAX_POLYGON", "measure_overhead"]

MAX_POLYGON = 256
"""Polygon vertices sent per region (the wire's limit); a longer polygon is decimated."""


def _region_msg(r: Region, nadir_px: tuple[float, float]) -> OverheadRegion:
    poly = np.asarray(r.polygon_px)
    if len(poly) > MAX_POLYGON:
        poly = poly[np.linspace(0, len(poly) - 1, MAX_POLYGON).astype(int)]
    try:
        g = grasp_of_region(r, nadir_px=nadir_px)
        angle, width, rnd, why = g.angle_rad, g.width_px, g.round, ""
    except ShapeError as exc:  # too small or degenerate to draw a grasp line
        angle, width, rnd, why = 0.0, 0.0, False, str(exc)[:4000]
    return OverheadRegion(
        centre_px=(float(r.centre_px[0]), float(r.centre_px[1])),
        area_px=float(r.area_px),
        polygon_px=[(float(x), float(y)) for x, y in poly],
        mean_yuv=(float(r.mean_yuv[0]), float(r.mean_yuv[1]), float(r.mean_yuv[2])),
        touches_border=bool(r.touches_border),
        grasp_angle_rad=float(angle),
        grasp_width_px=float(width),
        round=bool(rnd),
        grasp_reason=why,
    )


def measure_overhead(
    frame: ColourFrame, kinds: list[str], header: Header, marker: MarkerParams | None = None
) -> OverheadFeatures:
    """What ``kinds`` ask for in ``frame`` (RGB); failures are answers, not exceptions: the
    marker's reason, or the segmentation's ``message``."""
    img = frame.image.to_array()
    h, w = img.shape[:2]
    found: OverheadMarker | None = None
    regions: list[OverheadRegion] = []
    table_uv, message = (0.0, 0.0), ""
    if "marker" in kinds:
        try:
            m = find_marker(img, marker)
            found = OverheadMarker(
                found=True, x_px=float(m.centre_px[0]), y_px=float(m.centre_px[1]),
                area_px=float(m.area_px), roundness=float(m.roundness),
                reason=f"{m.candidates} candidate(s) of the marker's hue",
            )  # fmt: skip
        except VisionError as exc:
            found = OverheadMarker(found=False, reason=str(exc)[:4000])
    if "objects" in kinds:
        try:
            seg = segment_overhead(img)
        except VisionError as exc:
            message = str(exc)[:4000]
        else:
            table_uv = (float(seg.table.uv[0]), float(seg.table.uv[1]))
            # The camera looks (approximately) straight down: its foot is near the image
            # centre, from which the perspective stretches a standing cylinder's outline.
            nadir = (0.5 * (w - 1), 0.5 * (h - 1))
            regions = [_region_msg(r, nadir) for r in seg.regions[:64]]
    return OverheadFeatures(
        header=header, frame_seq=frame.frame_seq, capture_ns=frame.header.stamp_ns,
        width_px=w, height_px=h, marker=found, regions=regions, table_uv=table_uv,
        message=message,
    )  # fmt: skip
