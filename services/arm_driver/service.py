"""Arm driver service: the last line of defence between the bus and the arm.

It answers :class:`ArmCommand` requests (move absolute or relative, gripper, stop) and
streams :class:`ArmState`. Whatever it is sent, it checks the target against the safety
box, the speed limit and finite, unit orientations before the driver sees it; a refused
command gets a ``rejected`` reply naming the reason and the arm does not move.
"""

from __future__ import annotations

import argparse
import logging
import threading

import numpy as np

from protocol.bus import Refusal
from protocol.messages import (
    ArmCommand,
    ArmStateMsg,
    CommandReply,
    Gripper,
    MoveAbsolute,
    MoveRelative,
    Stop,
)
from services.arm_driver.config import ArmConfig
from vservo.drivers import ARM_DRIVERS, ArmDriver, DriverContext, load_driver
from vservo.errors import DriverError
from vservo.runtime import Service

log = logging.getLogger("vservo.arm_driver")


class ArmService(Service):
    name = "arm_driver"

    def __init__(self, args: argparse.Namespace) -> None:
        super().__init__(args)
        self.cfg = ArmConfig.from_args(args)
        self.busy = threading.Lock()
        self.cancel = threading.Event()
        self.driver: ArmDriver | None = None
        self._stop_state = threading.Event()

    def setup(self) -> None:
        self.driver = load_driver(
            ARM_DRIVERS, "arm", self.cfg.driver, ArmDriver, DriverContext(self.bus, {})
        )
        self.bus.serve(self.keys.arm_command, ArmCommand, self.on_command, workers=4)
        self.bus.subscribe(self.keys.arm_stop, ArmCommand, self.on_stop_topic)
        self.state_pub = self.bus.publisher(self.keys.arm_state, "state")
        threading.Thread(target=self._stream, name="arm-state", daemon=True).start()

    def _stream(self) -> None:
        period = 1.0 / self.cfg.state_hz
        while not self._stop_state.wait(period):
            assert self.driver is not None
            try:
                st = self.driver.state()
            except DriverError as exc:
                self.status, self.message = "degraded", str(exc)
                continue
            self.status, self.message = "ok", ""
            self.state_pub.put(ArmStateMsg(header=self.bus.header(stage="arm_state"), state=st))

    def teardown(self) -> None:
        self._stop_state.set()
        if self.driver is not None:
            self.driver.close()

    # ---------------------------------------------------------------- commands

    def on_stop_topic(self, cmd: ArmCommand) -> None:
        if isinstance(cmd.action, Stop):
            self._halt()
        else:
            self.bus.count("stop_topic_not_stop")
            log.warning(
                "ignored %s on the stop topic: only stop is accepted there",
                type(cmd.action).__name__,
            )

    def _halt(self) -> None:
        assert self.driver is not None
        self.cancel.set()
        self.driver.stop()

    def _reply(
        self, cmd: ArmCommand, status: str, reason: str = "", done_ns: int = 0
    ) -> CommandReply:
        assert self.driver is not None
        try:
            st = self.driver.state()
        except DriverError:
            st = None
        return CommandReply(
            header=self.bus.header(stage="arm_reply"),
            command_id=cmd.command_id,
            status=status,
            reason=reason,
            arm=st,
            done_ns=done_ns,
        )  # type: ignore[arg-type]

    def on_command(self, cmd: ArmCommand) -> CommandReply:
        assert self.driver is not None
        action = cmd.action
        if isinstance(action, Stop):
            self._halt()
            return self._reply(cmd, "done", "stopped")
        if not self.busy.acquire(blocking=False):
            self.bus.count("rejected:busy")
            return self._reply(
                cmd, "rejected", "busy: another motion is in progress; wait for it or send stop"
            )
        handed_off = False  # a non-waiting move's settle thread releases the lock itself
        try:
            self.cancel.clear()
            try:
                if isinstance(action, Gripper):
                    self._gripper(action)
                else:
                    self._move(action, cmd.speed_scale)
            except Refusal as exc:
                self.bus.count("rejected:" + exc.code)
                log.warning("command %d rejected: %s", cmd.command_id, exc)
                return self._reply(cmd, "rejected", str(exc))
            except DriverError as exc:
                self.bus.count("rejected:driver")
                log.warning("command %d failed in the driver: %s", cmd.command_id, exc)
                return self._reply(cmd, "rejected", str(exc))
            if not cmd.wait:
                handed_off = True
                threading.Thread(target=self._settle_in_background, daemon=True).start()
                return self._reply(cmd, "accepted")
            try:
                done = self.driver.wait_settled(self.cfg.settle_timeout_s, self.cancel)
            except DriverError as exc:
                return self._reply(cmd, "rejected", str(exc))
            return self._reply(cmd, "done", done_ns=done)
        finally:
            if not handed_off:
                self.busy.release()

    def _settle_in_background(self) -> None:
        assert self.driver is not None
        try:
            self.driver.wait_settled(self.cfg.settle_timeout_s, self.cancel)
        except DriverError as exc:
            log.warning("motion did not settle: %s", exc)
        finally:
            self.busy.release()

    def _gripper(self, g: Gripper) -> None:
        assert self.driver is not None
        if not 0.0 <= g.width_m <= self.cfg.max_gripper_m:
            raise Refusal(
                f"gripper width {g.width_m * 1e3:.1f} mm outside"
                f" [0, {self.cfg.max_gripper_m * 1e3:.0f}] mm",
                "out_of_range",
            )
        self.driver.set_gripper(g.width_m)

    def _move(self, action: MoveAbsolute | MoveRelative, speed_scale: float) -> None:
        assert self.driver is not None
        st = self.driver.state()
        if isinstance(action, MoveRelative):
            target = np.array(st.p_tip_base_m) + np.array(action.dp_base_m)
            quat = np.array(st.quat_tip_base)
        else:
            target = np.array(action.p_tip_base_m)
            quat = np.array(
                action.quat_tip_base if action.quat_tip_base is not None else st.quat_tip_base
            )
        if abs(float(np.linalg.norm(quat)) - 1.0) > 1e-3:
            raise Refusal(
                f"quat_tip_base has norm {np.linalg.norm(quat):.4f}; send a unit"
                " quaternion (w, x, y, z)",
                "bad_orientation",
            )
        box = self.cfg.box
        if not box.contains(target):
            raise Refusal(
                f"target {np.round(target, 4).tolist()} m is outside the working space"
                " and its safety margin"
                f" [{np.round(box.lo, 3).tolist()}, {np.round(box.hi, 3).tolist()}] m",
                "outside_working_space",
            )
        self.driver.move_to(
            target, quat / np.linalg.norm(quat), self.cfg.max_speed_m_s * speed_scale
        )
