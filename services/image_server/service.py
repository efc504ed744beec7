"""Image server: streams synchronised stereo frames and answers "capture now".

A capture request names ``not_before_ns`` (typically the end of the last motion); the
reply is a frame taken no earlier, so a controller never measures on an image of the
arm still moving. Frames go out with congestion control DROP: a slow viewer loses frames,
it never slows the camera.
"""

from __future__ import annotations

import argparse
import itertools
import logging
import threading
import time

from protocol.bus import Refusal
from protocol.messages import (
    CaptureRequest,
    ColourFrame,
    HeadState,
    HeadStateMsg,
    Image,
    Stamp,
    StereoFrame,
)
from services.image_server.config import ImageConfig
from vservo.errors import DriverError
from vservo.runtime import Service
from vservo.runtime.drivers import CAMERA_KIND, CameraDriver, load_driver

log = logging.getLogger("vservo.image_server")


class ImageService(Service):
    name = "image_server"

    def __init__(self, args: argparse.Namespace) -> None:
        super().__init__(args)
        self.cfg = ImageConfig.from_args(args)
        self.driver: CameraDriver | None = None
        self.frame_seq = itertools.count()
        self.overhead_seq = itertools.count()
        self.head: HeadState | None = None
        self._stop = threading.Event()

    def setup(self) -> None:
        # --noise-sigma reaches a driver that declares that option (the simulated one);
        # --driver-opt noise_sigma=... overrides it.
        self.driver = load_driver(
            CAMERA_KIND,
            self.cfg.driver,
            self.bus,
            self.cfg.driver_opt,
            service_defaults={"noise_sigma": self.cfg.noise_sigma},
        )
        self.bus.subscribe(self.keys.head_state, HeadStateMsg, self._on_head, latest_only=True)
        self.stereo_pub = self.bus.publisher(self.keys.stereo_frames, "frame")
        self.overhead_pub = self.bus.publisher(self.keys.overhead_frames, "frame")
        self.bus.serve(self.keys.stereo_capture, CaptureRequest, self.on_capture, workers=2)
        self.bus.serve(self.keys.overhead_capture, CaptureRequest, self.on_overhead)
        if self.cfg.fps > 0:
            threading.Thread(target=self._stream, name="stereo-stream", daemon=True).start()

    def teardown(self) -> None:
        self._stop.set()
        if self.driver is not None:
            self.driver.close()

    def _on_head(self, msg: HeadStateMsg) -> None:
        self.head = msg.state

    def _stereo(self, not_before_ns: int, timeout_s: float) -> StereoFrame:
        assert self.driver is not None
        # "capture" is the instant the images show; "grab" when this camera started making
        # them (a simulated camera renders a state it was sent earlier).
        t_grab = time.time_ns()
        cap = self.driver.grab_stereo(not_before_ns, timeout_s)
        head = cap.head or self.head
        trace = [Stamp(stage="capture", stamp_ns=cap.stamp_ns),
                 Stamp(stage="grab", stamp_ns=max(t_grab, cap.stamp_ns))]
        return StereoFrame(
            header=self.bus.header(stamp_ns=cap.stamp_ns, trace=trace, stage="image_server"),
            frame_seq=next(self.frame_seq),
            left=Image.from_array(cap.left),
            right=Image.from_array(cap.right),
            head=head,
        )

    def _stream(self) -> None:
        period = 1.0 / self.cfg.fps
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                frame = self._stereo(0, 1.0)
                self.stereo_pub.put(frame)
                self.status, self.message = "ok", ""
            except DriverError as exc:
                self.bus.count("stream_error")
                self.status, self.message = "degraded", str(exc)
                log.warning("stereo stream: %s", exc)
            next_t += period
            delay = next_t - time.monotonic()
            if delay < 0:  # render slower than the rate: skip, never queue frames
                self.bus.count("stream_overrun")
                next_t = time.monotonic()
                delay = 0.0
            self._stop.wait(delay)

    def on_capture(self, req: CaptureRequest) -> StereoFrame:
        try:
            frame = self._stereo(req.not_before_ns, req.timeout_s)
        except DriverError as exc:
            raise Refusal(str(exc), "timeout") from None
        if req.publish:
            self.stereo_pub.put(frame)
        return frame

    def on_overhead(self, req: CaptureRequest) -> ColourFrame:
        assert self.driver is not None
        try:
            img, stamp = self.driver.grab_overhead(req.not_before_ns, req.timeout_s)
        except DriverError as exc:
            raise Refusal(str(exc), "timeout") from None
        frame = ColourFrame(
            header=self.bus.header(stamp_ns=stamp, stage="image_server"),
            frame_seq=next(self.overhead_seq),
            image=Image.from_array(img),
        )
        if req.publish:
            self.overhead_pub.put(frame)
        return frame
