"""Head driver service: set-points for pan, tilt, vergence, zoom and focus within limits.

Answers :class:`HeadCommand` (absolute set-points, ``None`` keeps an axis) and streams
:class:`HeadState`. Limits come from the driver; a set-point outside them is refused
with the valid range, and the head does not move.
"""

from __future__ import annotations

import argparse
import logging
import threading

from protocol.bus import Refusal
from protocol.messages import CommandReply, HeadCommand, HeadStateMsg
from services.head_driver.config import HeadConfig
from vservo.errors import DriverError
from vservo.runtime import Service
from vservo.runtime.drivers import HEAD_KIND, HeadDriver, load_driver

log = logging.getLogger("vservo.head_driver")


class HeadService(Service):
    name = "head_driver"

    def __init__(self, args: argparse.Namespace) -> None:
        super().__init__(args)
        self.cfg = HeadConfig.from_args(args)
        self.driver: HeadDriver | None = None
        self.busy = threading.Lock()

    def setup(self) -> None:
        self.driver = load_driver(
            HEAD_KIND, self.cfg.driver, self.bus, self.cfg.driver_opt
        )
        self.bus.serve(self.keys.head_command, HeadCommand, self.on_command, workers=2)
        self.stream_state(self.keys.head_state, self.cfg.state_hz, lambda: HeadStateMsg(
            header=self.bus.header(stage="head_state"), state=self._driver().state()))

    def _driver(self) -> HeadDriver:
        assert self.driver is not None
        return self.driver

    def teardown(self) -> None:
        if self.driver is not None:
            self.driver.close()

    def _check(
        self, axis: str, values: tuple[float, ...], limits: dict[str, tuple[float, float]]
    ) -> None:
        lo, hi = limits[axis]
        for v in values:
            if not lo <= v <= hi:
                raise Refusal(f"{axis} = {v:.4f} outside its range [{lo}, {hi}]", "out_of_range")

    def on_command(self, cmd: HeadCommand) -> CommandReply:
        assert self.driver is not None
        if not self.busy.acquire(blocking=False):
            self.bus.count("rejected:busy")
            return CommandReply(
                header=self.bus.header(),
                command_id=cmd.command_id,
                status="rejected",
                reason="busy: the head is moving",
            )
        try:
            try:
                cur = self.driver.state()
                lim = self.driver.limits()
                pan = cur.pan_rad if cmd.pan_rad is None else cmd.pan_rad
                tilt = cur.tilt_rad if cmd.tilt_rad is None else cmd.tilt_rad
                verg = cur.vergence_rad if cmd.vergence_rad is None else cmd.vergence_rad
                focal = cur.focal_length_m if cmd.focal_length_m is None else cmd.focal_length_m
                focus = (
                    cur.focus_distance_m if cmd.focus_distance_m is None else cmd.focus_distance_m
                )
                self._check("pan_rad", (pan,), lim)
                self._check("tilt_rad", (tilt,), lim)
                self._check("vergence_rad", (verg,), lim)
                self._check("focal_length_m", focal, lim)
                self._check("focus_distance_m", focus, lim)
                self.driver.command(pan, tilt, verg, focal, focus)
                done = self.driver.wait_settled(self.cfg.settle_timeout_s) if cmd.wait else 0
            except (Refusal, DriverError) as exc:
                self.bus.count("rejected")
                log.warning("head command %d rejected: %s", cmd.command_id, exc)
                return CommandReply(
                    header=self.bus.header(),
                    command_id=cmd.command_id,
                    status="rejected",
                    reason=str(exc),
                )
            return CommandReply(
                header=self.bus.header(stage="head_reply"),
                command_id=cmd.command_id,
                status="done" if cmd.wait else "accepted",
                head=self.driver.state(),
                done_ns=done,
            )
        finally:
            self.busy.release()
