"""Recorder: writes what the cell sees and does to a Rerun recording (``.rrd``).

A bus subscriber like any viewer: the stereo images with the detected hand tip and light
spot drawn on them, the hand tip's 3D path in the base frame, the head state, and the
controller's cycles, on a ``time`` timeline (capture stamps) and a ``cycle`` timeline
(the controller's cycle or stop number). Images are JPEG-compressed and rate-limited
(``--image-hz``), so an hour of recording stays small; features and states are all kept.

``python -m vservo.launch.recorder --connect tcp/127.0.0.1:7447 --out run.rrd``;
open with ``rerun run.rrd``.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np

from protocol.bus import Bus
from protocol.keys import CellKeys
from protocol.messages import (
    ArmStateMsg,
    Calibrated,
    Features,
    HeadStateMsg,
    ServoStatus,
    StereoFrame,
)
from vservo.runtime import base_parser, setup_logging
from vservo.runtime.env import read_env

log = logging.getLogger("vservo.launch.recorder")

CAMS = ("left", "right")
COLOURS = {"hand_tip": (255, 64, 32), "light_spot": (40, 220, 255)}


def blueprint() -> Any:
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(origin="cameras/left", name="left camera"),
                rrb.Spatial2DView(origin="cameras/right", name="right camera"),
            ),
            rrb.Horizontal(
                rrb.Spatial3DView(origin="base", name="hand tip in the arm's base frame"),
                rrb.Vertical(
                    rrb.TimeSeriesView(origin="head", name="head"),
                    rrb.TimeSeriesView(origin="controller", name="controller"),
                ),
            ),
            row_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class Recorder:
    def __init__(self, bus: Bus, out: str, image_hz: float = 4.0) -> None:
        import rerun as rr

        self.rr = rr
        self.bus = bus
        self.lock = threading.Lock()
        self.image_period_ns = int(1e9 / image_hz) if image_hz > 0 else 0
        self.last_image_ns = 0
        self.frames: OrderedDict[int, StereoFrame] = OrderedDict()
        self.path: list[list[float]] = []
        self.cycle = 0
        rr.init("vservo", spawn=False)
        rr.save(out)
        rr.send_blueprint(blueprint())
        k = bus.keys
        bus.subscribe(k.stereo_frames, StereoFrame, self.on_frame, latest_only=True)
        bus.subscribe(k.features, Features, self.on_features, depth=32)
        bus.subscribe(k.arm_state, ArmStateMsg, self.on_arm, latest_only=True)
        bus.subscribe(k.head_state, HeadStateMsg, self.on_head, latest_only=True)
        bus.subscribe(k.servo_status, ServoStatus, self.on_status, depth=256)
        bus.subscribe(k.calibration, Calibrated, self.on_calibrated, depth=8)

    def _time(self, stamp_ns: int) -> None:
        self.rr.set_time("time", timestamp=stamp_ns * 1e-9)
        self.rr.set_time("cycle", sequence=self.cycle)

    def on_frame(self, f: StereoFrame) -> None:
        with self.lock:
            self.frames[f.frame_seq] = f
            while len(self.frames) > 8:
                self.frames.popitem(last=False)

    def on_features(self, feats: Features) -> None:
        with self.lock:
            frame = self.frames.get(feats.frame_seq)
            self._time(feats.capture_ns)
            due = feats.capture_ns - self.last_image_ns >= self.image_period_ns
            if frame is not None and due:
                self.last_image_ns = feats.capture_ns
                for name, img in zip(CAMS, (frame.left, frame.right), strict=True):
                    self.rr.log(
                        f"cameras/{name}", self.rr.Image(img.to_array()).compress(jpeg_quality=80)
                    )
            for p in feats.points:
                ent = f"cameras/{CAMS[p.camera]}/{p.kind}" if p.camera < 2 else None
                if ent is None:
                    continue
                if p.found:
                    self.rr.log(
                        ent,
                        self.rr.Points2D(
                            [[p.x_px, p.y_px]],
                            radii=4.0,
                            colors=[COLOURS.get(p.kind, (255, 255, 0))],
                            labels=[f"{p.kind} {p.confidence:.2f}"],
                        ),
                    )
                else:
                    self.rr.log(ent, self.rr.Clear(recursive=False))

    def on_arm(self, msg: ArmStateMsg) -> None:
        with self.lock:
            self._time(msg.header.stamp_ns)
            p = list(msg.state.p_tip_base_m)
            if not self.path or np.linalg.norm(np.subtract(p, self.path[-1])) > 5e-4:
                self.path.append(p)
                self.rr.log(
                    "base/hand_tip", self.rr.Points3D([p], radii=0.004, colors=[(255, 64, 32)])
                )
                self.rr.log(
                    "base/hand_tip_path", self.rr.LineStrips3D([self.path[-2000:]], radii=0.001)
                )
            self.rr.log("base/gripper_width_mm", self.rr.Scalars(msg.state.gripper_width_m * 1e3))

    def on_head(self, msg: HeadStateMsg) -> None:
        with self.lock:
            self._time(msg.header.stamp_ns)
            s = msg.state
            for name, v in (
                ("pan_deg", np.degrees(s.pan_rad)),
                ("tilt_deg", np.degrees(s.tilt_rad)),
                ("vergence_deg", np.degrees(s.vergence_rad)),
                ("focal_left_mm", s.focal_length_m[0] * 1e3),
                ("focal_right_mm", s.focal_length_m[1] * 1e3),
            ):
                self.rr.log(f"head/{name}", self.rr.Scalars(float(v)))

    def on_status(self, st: ServoStatus) -> None:
        with self.lock:
            self.cycle = st.cycle
            self._time(st.header.stamp_ns)
            self.rr.log(
                "controller/log", self.rr.TextLog(f"{st.task} cycle {st.cycle}: {st.message}")
            )
            self.rr.log(f"controller/{st.task}/error_norm", self.rr.Scalars(st.error_norm))
            if len(st.state) == 3:
                self.rr.log(
                    f"base/{st.task}_stops",
                    self.rr.Points3D([st.state], radii=0.003, colors=[(60, 200, 60)]),
                )

    def on_calibrated(self, c: Calibrated) -> None:
        """The samples (coloured by reprojection error), optical axes and camera centres."""
        with self.lock:
            self._time(c.header.stamp_ns)
            if c.samples_base_m:
                res = np.nan_to_num(np.array(c.residuals_px).max(axis=1), nan=0.0)
                hot = np.clip(res / 0.5, 0.0, 1.0)
                colours = np.column_stack([255 * hot, 255 * (1 - hot), 80 + 0 * hot]).astype(
                    np.uint8
                )
                self.rr.log(
                    "base/calibration/samples",
                    self.rr.Points3D(
                        c.samples_base_m,
                        radii=0.003,
                        colors=colours,
                        labels=[f"{r:.2f} px" for r in res],
                    ),
                )
            for cam in c.cameras:
                M = np.array(cam.M).reshape(3, 4)
                centre = np.linalg.svd(M)[2][-1]
                centre = centre[:3] / centre[3]
                self.rr.log(
                    f"base/calibration/{cam.name}/centre",
                    self.rr.Points3D([centre], radii=0.01, labels=[f"{cam.name} camera (from M)"]),
                )
                if cam.axis_p1_base_m is not None and cam.axis_p2_base_m is not None:
                    p1, p2 = np.array(cam.axis_p1_base_m), np.array(cam.axis_p2_base_m)
                    d = (p2 - p1) / np.linalg.norm(p2 - p1)
                    far = p2 + 0.3 * d
                    self.rr.log(
                        f"base/calibration/{cam.name}/optical_axis",
                        self.rr.LineStrips3D(
                            [[centre.tolist(), far.tolist()]],
                            radii=0.0015,
                            labels=[f"{cam.name} optical axis (servoed)"],
                        ),
                    )
                    self.rr.log(
                        f"base/calibration/{cam.name}/axis_points",
                        self.rr.Points3D([p1, p2], radii=0.005, colors=[(255, 200, 0)]),
                    )

    def close(self) -> None:
        with self.lock:
            self.rr.disconnect()


def build_parser() -> argparse.ArgumentParser:
    p = base_parser("recorder", "Record a cell to a Rerun file.")
    p.prog = "python -m vservo.launch.recorder"
    p.add_argument("--out", default="recording.rrd")
    p.add_argument("--image-hz", type=float, default=4.0)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args: argparse.Namespace = build_parser().parse_args(argv)
    setup_logging("recorder", args.log_level)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    bus_cfg = read_env().bus_config(args.connect, args.zenoh_config)
    bus = Bus(bus_cfg, CellKeys(args.cell), "recorder")
    rec = Recorder(bus, args.out, args.image_hz)
    log.info("recording cell %r to %s", args.cell, args.out)
    while not stop.wait(0.5):
        pass
    bus.close()
    rec.close()
    time.sleep(0.05)
    log.info("recording closed: %s", args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
