"""Features service: measures the hand tip (Section 4) and the light spot in both images.

Two paths: every streamed stereo frame is measured and the result published (viewers,
recorder), and a ``measure`` request asks the image server for a frame captured after a
given instant and answers with its features, which is what a servo cycle's measurement
function f_ms uses: no race between a motion's end and the frame that measures it.

A set-up step, ``acquire_templates``, takes each camera's finger-tip template from a
frame captured the same way (the hand at rest, both finger tips in view) and uses it from
then on instead of the drawn one; a refusal (tip not found, too close to the border)
changes neither camera's template and says why.

Another, ``spot_reference``, is told the light spot is off now: the next frame of both
cameras becomes the spot-off reference at its head pose (the light spot is then found in
what got brighter against it, :mod:`services.features.spot`), until cleared or replaced;
a spot found against it off where it was first found is the moved arm
(:mod:`services.features.spot_gate`).
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

import numpy as np

from protocol.bus import Refusal, RemoteError, RequestTimeout
from protocol.messages import (
    FINGER_END_KINDS,
    AcquireTemplatesReply,
    AcquireTemplatesRequest,
    AssemblyReply,
    AssemblyRequest,
    CaptureRequest,
    ColourFrame,
    Features,
    HeadState,
    Image,
    InspectReply,
    InspectRequest,
    MeasureRequest,
    OverheadFeatures,
    OverheadRequest,
    PointFeature,
    SpotReferenceReply,
    SpotReferenceRequest,
    Stamp,
    StereoFrame,
)
from services.features.assembly import measure_assembly
from services.features.cameras import CameraDetectors
from services.features.config import FeaturesConfig
from services.features.handtip import TemplateError
from services.features.inspection import InspectionSteps
from services.features.overhead import measure_overhead
from services.features.spot_gate import SpotGate
from services.features.types import PointResult
from vservo.runtime import Service

log = logging.getLogger("vservo.features")
_F = TypeVar("_F", StereoFrame, ColourFrame)

KINDS = ("hand_tip", "light_spot", "sharpness")
STREAM_KINDS = ("hand_tip", "light_spot")


class FeaturesService(Service):
    name = "features"

    def __init__(self, args: argparse.Namespace) -> None:
        super().__init__(args)
        self.cfg = FeaturesConfig.from_args(args)
        # One hand-tip detector (template, last width) and spot reference per camera.
        self.detectors = CameraDetectors(
            CameraDetectors.params_from(args), self.cfg.tip_templates
        )
        # The spot found against the reference, so the arm moved since cannot replace it.
        self.spot_gate = SpotGate()
        self.pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="camera")
        self._last_seq: int | None = None
        self._measuring = 0
        self._count_lock = threading.Lock()
        self.inspection = InspectionSteps()

    def setup(self) -> None:
        self.pub = self.bus.publisher(self.keys.features, "state")
        if self.cfg.stream:
            self.bus.subscribe(
                self.keys.stereo_frames, StereoFrame, self.on_frame, latest_only=True
            )
        self.bus.serve(self.keys.features_measure, MeasureRequest, self.on_measure, workers=2)
        self.bus.serve(
            self.keys.features_acquire_templates, AcquireTemplatesRequest, self.on_acquire_templates
        )
        self.bus.serve(
            self.keys.features_spot_reference, SpotReferenceRequest, self.on_spot_reference
        )
        self.bus.serve(self.keys.features_overhead, OverheadRequest, self.on_overhead)
        self.bus.serve(self.keys.features_inspect, InspectRequest, self.on_inspect)
        self.bus.serve(self.keys.features_assembly, AssemblyRequest, self.on_assembly)

    def _camera(self, cam: int, image: Image, kinds: tuple[str, ...] | list[str],
                head: HeadState | None = None) -> tuple[list[PointFeature], dict[str, float]]:
        """Everything measured in one camera's image."""
        img = self._grey(image)
        points: list[PointFeature] = []
        scalars: dict[str, float] = {}
        tip: PointResult | None = None
        for kind in kinds:
            if kind == "sharpness":
                continue
            if kind == "hand_tip":
                r = self.detectors.hand_tip(cam, img)
            else:
                found = self.detectors.light_spot(cam, img, head)
                r = self.spot_gate.check(cam, head, found)
                if found.found and not r.found:
                    self.bus.count("light_spot_off_anchor")
            if kind == "hand_tip":
                tip = r
            points.append(PointFeature(kind=kind, camera=cam, found=r.found, x_px=r.x_px,
                                       y_px=r.y_px, confidence=r.confidence,
                                       reason=r.reason[:4000]))
            if kind == "hand_tip" and r.found:
                # The fingers' width and direction: Section 7's scalar servos.
                scalars[f"finger_width_px_{cam}"] = r.finger_width_px
                scalars[f"finger_gap_px_{cam}"] = r.gap_px
                scalars[f"hand_direction_rad_{cam}"] = r.direction_rad
            if kind == "hand_tip" and r.found and len(r.finger_ends_px) == 4:
                # For the stereo consumer's perspective correction (vservo.vs.perspective).
                for k, end in enumerate(FINGER_END_KINDS):
                    x, y = r.finger_ends_px[2 * k : 2 * k + 2]
                    points.append(PointFeature(kind=end, camera=cam, found=True, x_px=x,
                                               y_px=y, confidence=r.confidence,
                                               reason="finger end centre, left to right"))
            self.bus.count(f"{kind}_{'found' if r.found else 'missed'}")
        if "sharpness" in kinds and tip is not None and tip.found:
            scalars[f"sharpness_{cam}"] = tip.sharpness
        return points, scalars

    def _grey(self, image: Image) -> np.ndarray:
        """(H, W) the image's grey levels (the first channel of a colour image, counted)."""
        img = image.to_array()
        if img.ndim != 2:
            self.bus.count("not_monochrome")
            img = np.asarray(img[..., 0])
        return img

    def measure(self, frame: StereoFrame, kinds: tuple[str, ...] | list[str]) -> Features:
        trace = [*frame.header.trace, Stamp(stage="features_rx", stamp_ns=time.time_ns())]
        if self.cfg.inject_delay_ms > 0:
            time.sleep(self.cfg.inject_delay_ms * 1e-3)
        # Both images at once: OpenCV releases the GIL, so the two cameras use two cores.
        right = self.pool.submit(self._camera, 1, frame.right, kinds, frame.head)
        points, scalars = self._camera(0, frame.left, kinds, frame.head)
        p1, s1 = right.result()
        points += p1
        scalars.update(s1)
        return Features(
            header=self.bus.header(stamp_ns=frame.header.stamp_ns, trace=trace, stage="features"),
            frame_seq=frame.frame_seq,
            capture_ns=frame.header.stamp_ns,
            points=points,
            scalars=scalars,
        )

    def _account(self, frame: StereoFrame) -> None:
        """Count frames the stream lost (sequence gaps: newest-only delivery, DROP) and frames
        older than the budget when they reach us."""
        age_ms = (time.time_ns() - frame.header.stamp_ns) * 1e-6
        if age_ms > self.cfg.stale_frame_ms:
            self.bus.count("stale_frames")
        if self._last_seq is not None and frame.frame_seq > self._last_seq + 1:
            self.bus.count("dropped_frames", frame.frame_seq - self._last_seq - 1)
        self._last_seq = frame.frame_seq

    def on_frame(self, frame: StereoFrame) -> None:
        self._account(frame)
        if self._measuring:
            # A servo cycle is waiting on a measurement: the control path gets the cores.
            self.bus.count("stream_skipped")
            return
        self.pub.put(self.measure(frame, STREAM_KINDS))

    def on_measure(self, req: MeasureRequest) -> Features:
        bad = [k for k in req.kinds if k not in KINDS]
        if "sharpness" in req.kinds and "hand_tip" not in req.kinds:
            raise Refusal(
                "sharpness is measured at the hand tip: ask for hand_tip too", "bad_request"
            )
        if bad:
            raise Refusal(
                f"unknown feature kind(s) {bad}; valid kinds: {', '.join(KINDS)}", "bad_request"
            )
        with self._on_request():
            return self._measure_fresh(req)

    @contextmanager
    def _on_request(self) -> Iterator[None]:
        """While a request is served, the stream's frames are skipped (see on_frame)."""
        with self._count_lock:
            self._measuring += 1
        try:
            yield
        finally:
            with self._count_lock:
                self._measuring -= 1

    def _capture(self, not_before_ns: int, timeout_s: float) -> StereoFrame:
        """A stereo frame captured after ``not_before_ns``; Refusal("unavailable") without one."""
        return self._request_frame(self.keys.stereo_capture, StereoFrame, not_before_ns, timeout_s)

    def _request_frame(self, key: str, cls: type[_F], not_before_ns: int, timeout_s: float) -> _F:
        """A frame of type ``cls`` from the image server's capture query ``key``."""
        try:
            return self.bus.request(
                key,
                CaptureRequest(
                    header=self.bus.header(), not_before_ns=not_before_ns, timeout_s=timeout_s
                ),
                cls,
                timeout_s=timeout_s + 1.0,
            )
        except (RemoteError, RequestTimeout) as exc:
            raise Refusal(f"no frame from the image server: {exc}", "unavailable") from None

    def _measure_fresh(self, req: MeasureRequest) -> Features:
        frame = self._capture(req.not_before_ns, req.timeout_s)
        feats = self.measure(frame, req.kinds)
        self.pub.put(feats)
        return feats

    def on_acquire_templates(self, req: AcquireTemplatesRequest) -> AcquireTemplatesReply:
        """Both cameras' finger-tip templates from a frame captured after
        ``req.not_before_ns``: ok with the detections' confidences and where they were
        saved, or ok=False with the detector's reason (neither template changed)."""
        with self._on_request():
            frame = self._capture(req.not_before_ns, req.timeout_s)
            trace = [*frame.header.trace, Stamp(stage="features_rx", stamp_ns=time.time_ns())]
            images = (self._grey(frame.left), self._grey(frame.right))
            # The confidences of the detections the templates are taken from, for the
            # caller's record (acquire_templates detects again on the same images).
            right = self.pool.submit(self.detectors.hand_tip, 1, images[1])
            found = (self.detectors.hand_tip(0, images[0]), right.result())
            confidence = [min(max(r.confidence, 0.0), 1.0) for r in found]
            try:
                self.detectors.acquire_templates(images)
            except TemplateError as exc:
                self.bus.count("templates_refused")
                log.warning("finger-tip templates not acquired: %s", exc)
                ok, message = False, str(exc)
            else:
                self.bus.count("templates_acquired")
                shown = " / ".join(f"{c:.2f}" for c in confidence)
                ok, message = True, f"finger-tip templates acquired (confidence {shown})"
                log.info("%s", message)
        return AcquireTemplatesReply(
            header=self.bus.header(stamp_ns=frame.header.stamp_ns, trace=trace, stage="features"),
            ok=ok,
            message=message[:4000],
            confidence=confidence,
            saved_path=(self.detectors.templates_path or "") if ok else "",
        )

    def on_spot_reference(self, req: SpotReferenceRequest) -> SpotReferenceReply:
        """The light spot is off now: both cameras' next frame captured after
        ``req.not_before_ns`` becomes the spot-off reference at that frame's head pose
        (``req.clear``: the reference is forgotten, no frame taken)."""
        if req.clear:
            self.detectors.clear_spot_reference()
            self.spot_gate.clear()
            self.bus.count("spot_reference_cleared")
            log.info("spot-off reference cleared")
            return SpotReferenceReply(
                header=self.bus.header(stage="features"), ok=True,
                message="spot-off reference cleared: the light spot is found without one",
            )  # fmt: skip
        with self._on_request():
            frame = self._capture(req.not_before_ns, req.timeout_s)
            trace = [*frame.header.trace, Stamp(stage="features_rx", stamp_ns=time.time_ns())]
            self.detectors.set_spot_reference(
                (self._grey(frame.left), self._grey(frame.right)), frame.head
            )
            self.spot_gate.reset(frame.head)
        self.bus.count("spot_reference_set")
        message = f"spot-off reference set from the frame captured at {frame.header.stamp_ns} ns"
        message += " (no head state: used for frames without one)" if frame.head is None else ""
        log.info("%s", message)
        return SpotReferenceReply(
            header=self.bus.header(stamp_ns=frame.header.stamp_ns, trace=trace, stage="features"),
            ok=True,
            message=message,
            head=frame.head,
        )

    def on_overhead(self, req: OverheadRequest) -> OverheadFeatures:
        """The calibration marker and/or the object regions (with grasp lines) in an
        overhead frame captured after ``req.not_before_ns`` (:mod:`services.features.overhead`)."""
        frame = self._request_frame(
            self.keys.overhead_capture, ColourFrame, req.not_before_ns, req.timeout_s
        )
        trace = [*frame.header.trace, Stamp(stage="features_rx", stamp_ns=time.time_ns())]
        out = measure_overhead(
            frame, list(req.kinds),
            self.bus.header(stamp_ns=frame.header.stamp_ns, trace=trace, stage="features"),
        )  # fmt: skip
        if out.marker is not None:
            self.bus.count(f"marker_{'found' if out.marker.found else 'missed'}")
        if "objects" in req.kinds:
            self.bus.count("overhead_segmented" if not out.message else "overhead_unsegmented")
        return out

    def on_assembly(self, req: AssemblyRequest) -> AssemblyReply:
        """One assembly measurement on both images of a frame captured after
        ``req.not_before_ns`` (:mod:`services.features.assembly`)."""
        with self._on_request():
            frame = self._capture(req.not_before_ns, req.timeout_s)
            trace = [*frame.header.trace, Stamp(stage="features_rx", stamp_ns=time.time_ns())]
            reply = AssemblyReply(
                header=self.bus.header(stamp_ns=frame.header.stamp_ns, trace=trace,
                                       stage="features"),
                action=req.action, ok=False, message="", capture_ns=frame.header.stamp_ns,
            )  # fmt: skip
            out = measure_assembly(req, [self._grey(frame.left), self._grey(frame.right)], reply)
        self.bus.count(f"assembly_{req.action}_{'ok' if out.ok else 'refused'}")
        if not out.ok:
            log.warning("assembly measurement refused: %s", out.message)
        return out

    def on_inspect(self, req: InspectRequest) -> InspectReply:
        """One step of the shape inspection on camera ``req.camera``'s image of a frame
        captured after ``req.not_before_ns`` (:mod:`services.features.inspection`)."""
        with self._on_request():
            frame = self._capture(req.not_before_ns, req.timeout_s)
            trace = [*frame.header.trace, Stamp(stage="features_rx", stamp_ns=time.time_ns())]
            img = self._grey(frame.left if req.camera == 0 else frame.right)
            tip = None
            if req.action in ("pattern_view", "view"):
                tip = self.detectors.hand_tip(req.camera, img)
            reply = InspectReply(
                header=self.bus.header(stamp_ns=frame.header.stamp_ns, trace=trace,
                                       stage="features"),
                action=req.action, ok=False, message="", capture_ns=frame.header.stamp_ns,
            )  # fmt: skip
            out = self.inspection.step(req, img, tip, reply)
        self.bus.count(f"inspect_{req.action}_{'ok' if out.ok else 'refused'}")
        if not out.ok:
            log.warning("inspection step refused: %s", out.message)
        return out
