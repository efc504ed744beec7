"""The features service's detectors and their state, one set per camera.

* A hand-tip detector per camera (each keeps its camera's finger-tip template and the last
  width and direction it measured). Templates acquired at set-up are loaded from, and
  saved to, one ``.npz`` (``--tip-templates``, by convention beside the calibration file:
  ``runs/calibration.tip_templates.npz``); until one is acquired the drawn template is used.
* A spot-off reference frame per camera for the light spot, valid for the head pose it was
  taken at: a frame taken at another pose (or zoom) is measured without it.

Templates are acquired through :meth:`CameraDetectors.acquire_templates` (the service's
``features/acquire_templates`` queryable, which the calibrate job calls at its first place);
spot references through :meth:`CameraDetectors.set_spot_reference` (no message sets one
yet: without it the spot is found by its scored candidates).
"""

from __future__ import annotations

import logging
import os
import threading
from dataclasses import replace

import numpy as np

from protocol.messages import HeadState
from services.features.handtip import HandTipDetector, HandTipParams, TipTemplate
from services.features.handtip.template import TemplateError, load_templates, save_templates
from services.features.spot import SpotParams, detect_light_spot
from services.features.types import PointResult

log = logging.getLogger("vservo.features")

CAMERAS = (0, 1)


def _same_pose(a: HeadState | None, b: HeadState | None) -> bool:
    if a is None or b is None:
        return a is b
    angles = (a.pan_rad - b.pan_rad, a.tilt_rad - b.tilt_rad, a.vergence_rad - b.vergence_rad)
    focal = np.subtract(a.focal_length_m, b.focal_length_m)
    return bool(np.abs(angles).max() < 1e-4 and np.abs(focal).max() < 1e-6)


SPOT_AREA_FOCAL_M = 0.017
"""The focal length :attr:`SpotParams.spot_area_px` is stated for."""


def spot_params(head: HeadState | None, cam: int) -> SpotParams:
    """The spot's size prior at this camera's zoom: its image area goes with the focal
    length squared (Table 3's zoomed-out rows, 11.25 mm: 17 px instead of 40, which the
    17 mm prior scored below the arm's highlights)."""
    p = SpotParams()
    if head is None or not head.focal_length_m[cam] > 0:
        return p
    scale = (float(head.focal_length_m[cam]) / SPOT_AREA_FOCAL_M) ** 2
    return replace(p, spot_area_px=p.spot_area_px * scale)


class CameraDetectors:
    """Hand-tip and light-spot detection for the stereo pair, with per-camera state."""

    def __init__(self, params: HandTipParams | None = None, templates_path: str | None = None
                 ) -> None:  # fmt: skip
        p = params or HandTipParams()
        self.tips = tuple(HandTipDetector(p) for _ in CAMERAS)
        self.templates_path = templates_path
        self._refs: dict[int, tuple[np.ndarray, HeadState | None]] = {}
        self._lock = threading.Lock()
        if templates_path and os.path.exists(templates_path):
            for cam, tpl in load_templates(templates_path).items():
                if cam in CAMERAS:
                    self.tips[cam].template = tpl
            log.info("finger-tip templates loaded from %s", templates_path)

    @staticmethod
    def params_from(args: object) -> HandTipParams:
        """Detector settings from the service's flags (absent flags keep the defaults)."""
        p = HandTipParams()
        # getattr: the detectors also run outside the service (labs, tests) with a subset.
        return replace(
            p,
            end_face_depth_mm=float(getattr(args, "finger_end_face_mm", p.end_face_depth_mm)),
            view_elevation_deg=float(getattr(args, "view_elevation_deg", p.view_elevation_deg)),
        )

    # ------------------------------------------------------------------ detection

    def hand_tip(self, cam: int, img: np.ndarray) -> PointResult:
        return self.tips[cam].detect(img)

    def light_spot(self, cam: int, img: np.ndarray, head: HeadState | None) -> PointResult:
        ref = self._refs.get(cam)
        use = ref[0] if ref is not None and _same_pose(ref[1], head) else None
        if use is not None and use.shape != img.shape:
            use = None
        return detect_light_spot(img, use, spot_params(head, cam))

    # ------------------------------------------------------------------ set-up

    def set_spot_reference(self, images: tuple[np.ndarray, np.ndarray], head: HeadState | None
                           ) -> None:  # fmt: skip
        """Frames of both cameras with the light spot OFF, at head pose ``head``."""
        with self._lock:
            for cam, img in zip(CAMERAS, images, strict=True):
                self._refs[cam] = (np.array(img, np.uint8, copy=True), head)

    def clear_spot_reference(self) -> None:
        with self._lock:
            self._refs.clear()

    def acquire_templates(self, images: tuple[np.ndarray, np.ndarray]) -> dict[int, TipTemplate]:
        """Detect the hand tip in both images (the hand still, fingers in view) and take each
        camera's template from its image; saved to ``templates_path`` when set. Raises
        TemplateError (with the detector's reason) if a camera has no confident detection;
        then neither camera's template changes."""
        out: dict[int, TipTemplate] = {}
        with self._lock:
            for cam, img in zip(CAMERAS, images, strict=True):
                r = self.tips[cam].detect(img)
                try:
                    out[cam] = self.tips[cam].template_from(img, r)
                except TemplateError as exc:
                    raise TemplateError(f"camera {cam}: {exc}") from None
            for cam, tpl in out.items():  # both or neither
                self.tips[cam].template = tpl
            if self.templates_path:
                save_templates(self.templates_path, out)
                log.info("finger-tip templates saved to %s", self.templates_path)
        return out
