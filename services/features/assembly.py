"""The features service's side of the assembly servo (Section 8): the plate, the hole and
the held cylinder in both images of one stereo frame (``AssemblyRequest``).

Stateless: the controller keeps the plate (found once, before the peg comes near) and
sends it back with each ``hole`` and ``peg`` request, so a restarted service loses
nothing. The vision is :mod:`vservo.vision.assembly`; a refusal names the image and the
reason. With ``record_dir`` both images are written with the ellipses and tangent points
drawn (``assembly_<action>_<left|right>.png``).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence

import cv2
import msgspec
import numpy as np

from protocol.messages import AssemblyReply, AssemblyRequest, HalfEllipseSeen, PlateSeen
from vservo.cell.board import BOARD_PLATE_SIZE_M
from vservo.vision import VisionError
from vservo.vision.assembly import (
    PlateLines,
    TangentFeature,
    hole_feature,
    peg_feature,
    plate_lines,
)
from vservo.vision.board import find_plate
from vservo.vision.half_ellipse import Ellipse

__all__ = ["measure_assembly"]

log = logging.getLogger("vservo.features")
_SIDES = ("left", "right")


def _plate_msg(p: PlateLines) -> PlateSeen:
    return PlateSeen(corners_px=[(float(x), float(y)) for x, y in p.corners_px],
                     vanishing_h=tuple(float(v) for v in p.vanishing_h))  # type: ignore[arg-type]


def _seen(f: TangentFeature) -> HalfEllipseSeen:
    e = f.half.ellipse
    return HalfEllipseSeen(
        tangent_px=(float(f.tangent_px[0]), float(f.tangent_px[1])), centre_px=e.centre_px,
        a_px=e.a_px, b_px=e.b_px, angle_rad=e.angle_rad, coverage=f.half.coverage,
        rms_px=f.half.rms_px,
    )  # fmt: skip


def _record(record_dir: str, action: str, side: str, img: np.ndarray,
            found: Sequence[TangentFeature], plate: PlateLines | None) -> None:  # fmt: skip
    """The image with the plate, the half-ellipses and the tangent points drawn."""
    try:
        os.makedirs(record_dir, exist_ok=True)
        out = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        if plate is not None:
            cv2.polylines(out, [np.round(plate.corners_px).astype(np.int32)], True,
                          (255, 160, 0), 1)  # fmt: skip
        for f, col in zip(found, ((0, 0, 255), (0, 200, 0)), strict=False):
            pts = f.half.ellipse.points(np.linspace(0.0, math.pi, 60))
            cv2.polylines(out, [np.round(pts).astype(np.int32)], False, col, 1)
            x, y = f.tangent_px
            cv2.circle(out, (round(x), round(y)), 3, col, -1)
            x0, y0, x1, y1 = f.window
            cv2.rectangle(out, (x0, y0), (x1, y1), (120, 120, 120), 1)
        cv2.imwrite(os.path.join(record_dir, f"assembly_{action}_{side}.png"), out)
    except (OSError, cv2.error) as exc:  # a report's image is not worth the measurement
        log.warning("assembly image not recorded in %s: %s", record_dir, exc)


def _plates(req: AssemblyRequest, images: Sequence[np.ndarray]) -> list[PlateLines]:
    if req.action == "plate":
        out = []
        for side, img in zip(_SIDES, images, strict=True):
            try:
                out.append(plate_lines(find_plate(img), BOARD_PLATE_SIZE_M))
            except VisionError as exc:
                raise VisionError(f"{side} image: {exc}") from None
        return out
    if len(req.plates) != 2:
        raise VisionError(f"a '{req.action}' request needs both plates from a 'plate' request, "
                          f"got {len(req.plates)}")  # fmt: skip
    return [plate_lines(np.asarray(p.corners_px, float), BOARD_PLATE_SIZE_M) for p in req.plates]


def measure_assembly(req: AssemblyRequest, images: Sequence[np.ndarray],
                     reply: AssemblyReply) -> AssemblyReply:  # fmt: skip
    """``reply`` (its header and capture instant set) completed for ``req`` on the (left,
    right) grey images (H, W) uint8 of one frame; ``ok`` False with the cause when any
    image fails."""
    try:
        plates = _plates(req, images)
        holes: list[TangentFeature] = []
        pegs: list[TangentFeature] = []
        want_hole = req.action == "hole" or (req.action == "peg" and req.hole_radius_m > 0
                                              and not req.hole_seen)
        if req.hole_seen and len(req.hole_seen) != 2:
            raise VisionError(f"hole_seen needs the hole in both images, got {len(req.hole_seen)}")
        if req.action == "peg" and len(req.peg_outline_px) != 2:
            raise VisionError("a 'peg' request needs the predicted outline in both images, "
                              f"got {len(req.peg_outline_px)}")  # fmt: skip
        if want_hole and req.hole_radius_m <= 0:
            raise VisionError("a 'hole' request needs hole_radius_m > 0 (the hole chosen)")
        for i, (side, img, pl) in enumerate(zip(_SIDES, images, plates, strict=True)):
            try:
                h = (hole_feature(img, pl, req.hole_centre_plate_m, req.hole_radius_m, req.rule)
                     if want_hole else None)  # fmt: skip
                if h is not None:
                    holes.append(h)
                if req.action == "peg":
                    rim = (h.half.ellipse if h is not None else
                           _ellipse(req.hole_seen[i]) if req.hole_seen else None)  # fmt: skip
                    pegs.append(peg_feature(img, pl, np.asarray(req.peg_outline_px[i], float),
                                            req.rule, exclude=rim))  # fmt: skip
            except VisionError as exc:
                what = "hole" if want_hole and len(holes) <= i else "peg"
                raise VisionError(f"{side} image, {what}: {exc}") from None
            if req.record_dir:
                _record(req.record_dir, req.action, side, img, holes[i:i + 1] + pegs[i:i + 1], pl)
    except VisionError as exc:
        return _with(reply, ok=False, message=str(exc))
    return _with(reply, ok=True, message="", plates=[_plate_msg(p) for p in plates],
                 hole=[_seen(h) for h in holes], peg=[_seen(p) for p in pegs])  # fmt: skip


def _ellipse(h: HalfEllipseSeen) -> Ellipse:
    return Ellipse(h.centre_px, h.a_px, h.b_px, h.angle_rad)


def _with(reply: AssemblyReply, **kw: object) -> AssemblyReply:
    return msgspec.structs.replace(reply, **kw)
