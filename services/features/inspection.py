"""The features service's side of the shape inspection (Section 7): the finger pattern of a
viewing set-up, the held object's region against the background, the board's holes.

Each step is one request on one camera's image of a fresh frame (``InspectRequest``):
``pattern_view`` and ``view`` keep their frame (and the fingers found in it) until the
``pattern_background`` or ``background`` that completes them; those compute, store the
pattern (to the request's ``setup_path``) or describe the object's region. A step out of
order, a missing pattern file, fingers not found, an object not between them: the reply
says so (``ok`` False) and nothing is kept. The vision is in :mod:`vservo.vision`.
"""

from __future__ import annotations

import logging
import os
import threading
from dataclasses import dataclass

import cv2
import numpy as np

from protocol.messages import BoardHole, Fingers, InspectReply, InspectRequest, ShapeRegion
from protocol.messages.inspection import MAX_CONTOUR
from services.features.types import PointResult
from vservo.cell import GRASP
from vservo.cell.board import BOARD_PLATE_SIZE_M
from vservo.errors import VservoError
from vservo.handling.viewing import fingers_m_per_px
from vservo.vision import VisionError
from vservo.vision.ar_shape import ArShape, ar_descriptor, largest_contour, smoothed_mask
from vservo.vision.board import BoardHoles, BoardParams, board_holes
from vservo.vision.inspection import (
    FingerGeometry,
    FingerPattern,
    ObjectRegion,
    acquire_pattern,
    object_region,
)

__all__ = ["SHAPE_SMOOTHING_M", "InspectionSteps"]

SHAPE_SMOOTHING_M = 0.0015
"""Every outline (peg and holes) is smoothed by this much in metres before it is described
(:func:`vservo.vision.ar_shape.smoothed_mask`): the holes' rectified view resolves ~1.7 mm
across the plate, the peg's view 0.6 mm; measured on the live cell's images, without it the
square, the prism and the flat cuboid all read as the rectangle, with it each its own hole."""

log = logging.getLogger("vservo.features")


@dataclass
class _Pending:
    action: str
    image: np.ndarray
    fingers: FingerGeometry


def _fingers(r: PointResult, opening_m: float) -> FingerGeometry:
    return FingerGeometry(
        tip_px=np.array([r.x_px, r.y_px]), direction_rad=r.direction_rad,
        finger_width_px=r.finger_width_px, gap_px=r.gap_px, opening_m=opening_m,
    )  # fmt: skip


def _fingers_msg(r: PointResult) -> Fingers:
    return Fingers(tip_px=(r.x_px, r.y_px), direction_rad=r.direction_rad,
                   finger_width_px=max(r.finger_width_px, 0.0), gap_px=max(r.gap_px, 0.0),
                   confidence=min(max(r.confidence, 0.0), 1.0))  # fmt: skip


def _contour(c: np.ndarray) -> list[tuple[float, float]]:
    step = max(1, int(np.ceil(len(c) / MAX_CONTOUR)))
    return [(float(x), float(y)) for x, y in np.asarray(c, float)[::step][:MAX_CONTOUR]]


def shape_region(shape: ArShape, contour: np.ndarray, area_px: float, centre_px: np.ndarray
                 ) -> ShapeRegion:  # fmt: skip
    """The wire form of a described region (``centre_px`` (2,) in its image)."""
    (_, _), (a, b), _ = cv2.minAreaRect(np.asarray(contour, np.float32).reshape(-1, 1, 2))
    return ShapeRegion(
        extent_px=(float(max(a, b)), float(min(a, b))),
        centre_px=(float(centre_px[0]), float(centre_px[1])),
        area_px=float(area_px),
        equivalent_diameter_px=float(2.0 * np.sqrt(max(area_px, 0.0) / np.pi)),
        contour_px=_contour(contour),
        features=[float(v) for v in shape.features],
        mean_radius_px=float(shape.mean_radius_px),
    )


def _masks(region: ObjectRegion) -> dict[str, np.ndarray]:
    """The intermediate binary images of Fig. 8 (c), (d) as 8-bit images."""
    u8 = {k: (getattr(region, k).astype(np.uint8) * 255)
          for k in ("difference", "suppressed", "hand", "mask")}  # fmt: skip
    return {"difference": u8["difference"], "suppressed": u8["suppressed"],
            "hand_pattern": u8["hand"], "region": u8["mask"]}  # fmt: skip


def _outlined(found: BoardHoles) -> np.ndarray:
    """The rectified board with every hole's outline and index drawn."""
    img = cv2.cvtColor(found.rectified, cv2.COLOR_GRAY2BGR)
    for k, h in enumerate(found.holes):
        x, y, _, _ = h.bbox_px
        c = largest_contour(h.mask) + np.array([x, y])
        cv2.polylines(img, [np.round(c).astype(np.int32)], True, (0, 0, 255), 1)
        cx, cy = (int(v) for v in h.centre_rectified_px)
        cv2.putText(img, str(k), (cx - 4, cy + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (0, 200, 0), 1)  # fmt: skip
    return img


class InspectionSteps:
    """The pending view of one inspection and the loaded finger patterns."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pending: _Pending | None = None
        self._patterns: dict[str, FingerPattern] = {}

    def step(self, req: InspectRequest, image: np.ndarray, tip: PointResult | None,
             reply: InspectReply) -> InspectReply:  # fmt: skip
        """``reply`` (header, capture instant, action set; ok False) completed by the step."""
        with self._lock:
            self._images: dict[str, np.ndarray] = {req.action: image}
            try:
                return self._step(req, image, tip, reply)
            except (VisionError, VservoError, OSError, ValueError) as exc:
                reply.ok, reply.message = False, f"{req.action}: {exc}"[:4000]
                return reply
            finally:
                if req.record_dir:
                    self._save(req.record_dir)

    def _save(self, d: str) -> None:
        """The step's images as PNG (a viewer's; a failure to write loses nothing else)."""
        try:
            os.makedirs(d, exist_ok=True)
            for name, img in self._images.items():
                cv2.imwrite(os.path.join(d, f"{name}.png"), img)
        except (OSError, cv2.error) as exc:
            log.warning("inspection images not written to %s: %s", d, exc)

    def _step(self, req: InspectRequest, image: np.ndarray, tip: PointResult | None,
              reply: InspectReply) -> InspectReply:  # fmt: skip
        a = req.action
        if a == "board":
            return self._board(image, reply)
        if a in ("pattern_view", "view"):
            self._pending = None
            if tip is None or not tip.found:
                why = tip.reason if tip is not None else "not measured"
                raise VisionError(f"the fingers were not found in camera {req.camera}: {why}")
            self._pending = _Pending(a, image, _fingers(tip, req.opening_m))
            reply.fingers = _fingers_msg(tip)
            reply.ok, reply.message = True, f"{a} kept; now move the hand out of view"
            return reply
        want = "pattern_view" if a == "pattern_background" else "view"
        p, self._pending = self._pending, None
        if p is None or p.action != want:
            raise VisionError(f"no {want} was taken before this {a}: ask for {want} first")
        if not req.setup_path:
            raise VisionError("setup_path names no finger-pattern file")
        if a == "pattern_background":
            pattern = acquire_pattern(p.image, image, p.fingers)
            pattern.save(req.setup_path)
            self._patterns[req.setup_path] = pattern
            reply.ok, reply.message = True, f"finger pattern saved to {req.setup_path}"
            return reply
        pattern = self._patterns.get(req.setup_path) or FingerPattern.load(req.setup_path)
        self._patterns[req.setup_path] = pattern
        self._images["view"] = p.image
        region = object_region(p.image, image, pattern, p.fingers)
        self._images.update(_masks(region))
        f = p.fingers
        m_per_px = fingers_m_per_px(f.gap_px, f.finger_width_px, req.opening_m,
                                    GRASP.finger_width_m)  # fmt: skip
        shape = ar_descriptor(smoothed_mask(region.mask, SHAPE_SMOOTHING_M / m_per_px))
        reply.region = shape_region(shape, largest_contour(region.mask),
                                    float(region.mask.sum()), region.centre_px)
        reply.ok, reply.message = True, "object region described"
        reply.notes = f"{region.notes}; outline smoothed by {1e3 * SHAPE_SMOOTHING_M:.1f} mm"
        return reply

    def _board(self, image: np.ndarray, reply: InspectReply) -> InspectReply:
        params = BoardParams(plate_size_m=BOARD_PLATE_SIZE_M)
        found = board_holes(image, params)
        self._images["board_rectified"] = _outlined(found)
        holes = []
        sigma = SHAPE_SMOOTHING_M / params.m_per_px
        for k, h in enumerate(found.holes):
            shape = ar_descriptor(smoothed_mask(h.mask, sigma))
            holes.append(BoardHole(
                index=k,
                centre_plate_m=(float(h.centre_plate_m[0]), float(h.centre_plate_m[1])),
                centre_px=(float(h.centre_px[0]), float(h.centre_px[1])),
                mean_radius_m=float(h.mean_radius_m), area_m2=float(h.area_m2),
                region=shape_region(shape, largest_contour(h.mask) + np.array(h.bbox_px[:2]),
                                    float(h.mask.sum()), h.centre_rectified_px),
            ))  # fmt: skip
        reply.holes, reply.m_per_px = holes, float(found.m_per_px)
        reply.ok, reply.message = True, f"{len(holes)} holes on the board"
        return reply
