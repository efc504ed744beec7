"""Arm driver service: the last line of defence between the bus and the arm.

It answers :class:`ArmCommand` requests (move absolute or relative, gripper, stop) and
streams :class:`ArmState`. Whatever it is sent, before the driver moves anything it checks

* the command's age (a command issued before a network or router outage is refused, never
  executed late) and a command rate limit;
* the target against the safety box and the orientation for a unit quaternion;
* the joint solution against the joint limits less a margin, and the arm Jacobian's
  condition number: slow down above ``slow_condition``, refuse above ``halt_condition``
  (as MoveIt Servo does near singularities);
* speed and acceleration limits (the driver times the motion from them).

A leased command (``lease_ms`` > 0) is kept alive by its sender; when the keepalives stop
(sender killed, network cut) the watchdog halts the arm within the lease. A refused
command gets a ``rejected`` reply naming the reason, and the arm does not move.
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from collections import deque

import numpy as np

from protocol.bus import Refusal
from protocol.messages import (
    ArmCommand,
    ArmStateMsg,
    CommandReply,
    Gripper,
    Keepalive,
    MoveAbsolute,
    MoveRelative,
    Stamp,
    Stop,
)
from services.arm_driver.config import ArmConfig
from vservo.errors import DriverError
from vservo.runtime import Service
from vservo.runtime.drivers import ARM_KIND, ArmDriver, load_driver

log = logging.getLogger("vservo.arm_driver")


class ArmService(Service):
    name = "arm_driver"
    HALT_RELEASE_S = 0.5
    """How long a command waits for a just-halted motion to let go of the arm."""

    def __init__(self, args: argparse.Namespace) -> None:
        super().__init__(args)
        self.cfg = ArmConfig.from_args(args)
        self.busy = threading.Lock()
        self.cancel = threading.Event()
        self._halt_reason = ""
        """Why the running motion was halted (its reply says so)."""
        self.driver: ArmDriver | None = None
        self._lease_lock = threading.Lock()
        self._lease: tuple[int, float, float, str] | None = None
        """(command id, lease s, last keepalive monotonic s, sender) of the running motion."""
        self._owner = ""
        """Liveliness key of the running motion's sender."""
        self._recent: deque[float] = deque()

    def setup(self) -> None:
        self.driver = load_driver(
            ARM_KIND, self.cfg.driver, self.bus, self.cfg.driver_opt
        )
        self.bus.serve(self.keys.arm_command, ArmCommand, self.on_command, workers=4)
        self.bus.subscribe(self.keys.arm_stop, ArmCommand, self.on_stop_topic)
        self.bus.subscribe(self.keys.arm_keepalive, Keepalive, self.on_keepalive, depth=256)
        self.bus.watch_liveliness(self.keys.alive_any, self.on_liveliness)
        self.stream_state(self.keys.arm_state, self.cfg.state_hz, lambda: ArmStateMsg(
            header=self.bus.header(stage="arm_state"), state=self._driver().state()))
        threading.Thread(target=self._watchdog, name="arm-watchdog", daemon=True).start()

    def _driver(self) -> ArmDriver:
        assert self.driver is not None
        return self.driver

    def teardown(self) -> None:
        if self.driver is not None:
            self.driver.close()

    # ---------------------------------------------------------------- watchdog

    def on_keepalive(self, k: Keepalive) -> None:
        with self._lease_lock:
            if self._lease is not None and self._lease[0] == k.command_id:
                cid, lease, _, sender = self._lease
                self._lease = (cid, lease, time.monotonic(), sender)
            else:
                return
        assert self.driver is not None
        self.driver.keepalive()

    def on_liveliness(self, key: str, alive: bool) -> None:
        with self._lease_lock:
            owner = self._owner
        if alive or not owner or key != owner:
            return
        with self._lease_lock:
            self._lease = None
            self._owner = ""
        self.bus.count("watchdog_halt:owner_gone")
        log.error("watchdog: the sender of the running motion is gone (%s): halting the arm", key)
        try:
            self._halt(f"its sender is gone ({key})")
        except DriverError as exc:
            log.error("watchdog could not halt the arm: %s", exc)

    def _watchdog(self) -> None:
        # Checks 5 times per shortest lease: a dead sender halts the arm within ~1.2 leases.
        while not self.stopping.wait(0.01):
            with self._lease_lock:
                lease = self._lease
            if lease is None:
                continue
            cid, lease_s, last, sender = lease
            silent = time.monotonic() - last
            if silent > lease_s:
                with self._lease_lock:
                    self._lease = None
                self.bus.count("watchdog_halt")
                log.error("watchdog: no keepalive for command %d from %s for %.0f ms (lease"
                          " %.0f ms): halting the arm", cid, sender, silent * 1e3, lease_s * 1e3)
                try:
                    self._halt(f"no keepalive from {sender} for {silent * 1e3:.0f} ms (lease"
                               f" {lease_s * 1e3:.0f} ms)")
                except DriverError as exc:
                    log.error("watchdog could not halt the arm: %s", exc)

    # ---------------------------------------------------------------- commands

    def on_stop_topic(self, cmd: ArmCommand) -> None:
        if isinstance(cmd.action, Stop):
            self._halt("stop on the stop topic")
        else:
            self.bus.count("stop_topic_not_stop")
            log.warning(
                "ignored %s on the stop topic: only stop is accepted there",
                type(cmd.action).__name__,
            )

    def _halt(self, reason: str) -> None:
        assert self.driver is not None
        self._halt_reason = reason
        self.cancel.set()
        self.driver.stop()

    def _reply(self, cmd: ArmCommand, status: str, reason: str = "", done_ns: int = 0,
               trace: list[Stamp] | None = None) -> CommandReply:
        assert self.driver is not None
        try:
            st = self.driver.state()
        except DriverError:
            st = None
        return CommandReply(
            header=self.bus.header(trace=trace, stage="arm_reply"),
            command_id=cmd.command_id, status=status, reason=reason, arm=st,  # type: ignore[arg-type]
            done_ns=done_ns,
        )

    def _admit(self, cmd: ArmCommand) -> None:
        """Age and rate checks that apply to every command but stop."""
        age_s = (time.time_ns() - cmd.header.stamp_ns) * 1e-9
        if age_s > self.cfg.max_command_age_s:
            raise Refusal(f"stale command: issued {age_s * 1e3:.0f} ms ago (limit"
                          f" {self.cfg.max_command_age_s * 1e3:.0f} ms), e.g. before an outage;"
                          " send it again", "stale")
        now = time.monotonic()
        while self._recent and now - self._recent[0] > 1.0:
            self._recent.popleft()
        if len(self._recent) >= self.cfg.max_commands_per_s:
            raise Refusal(f"rate limit: more than {self.cfg.max_commands_per_s} commands per"
                          " second", "rate_limit")
        self._recent.append(now)

    def on_command(self, cmd: ArmCommand) -> CommandReply:
        assert self.driver is not None
        trace = [Stamp(stage="arm_rx", stamp_ns=time.time_ns())]
        action = cmd.action
        if isinstance(action, Stop):
            self._halt("stop command")
            return self._reply(cmd, "done", "stopped", trace=trace)
        try:
            self._admit(cmd)
        except Refusal as exc:
            self.bus.count("rejected:" + exc.code)
            log.warning("command %d rejected: %s", cmd.command_id, exc)
            return self._reply(cmd, "rejected", str(exc), trace=trace)
        # A halted motion's waiter lets go of the arm within a joint-state period: a command
        # sent right after a stop waits that long; one sent during a motion is refused.
        halted = self.cancel.is_set()
        if not (self.busy.acquire(timeout=self.HALT_RELEASE_S) if halted
                else self.busy.acquire(blocking=False)):
            self.bus.count("rejected:busy")
            return self._reply(
                cmd, "rejected", "busy: another motion is in progress; wait for it or send stop",
                trace=trace)
        handed_off = False  # a non-waiting move's settle thread releases the lock itself
        try:
            self.cancel.clear()
            self._halt_reason = ""
            if cmd.lease_ms > 0:
                with self._lease_lock:
                    self._lease = (cmd.command_id, cmd.lease_ms * 1e-3, time.monotonic(),
                                   cmd.header.sender)
                    self._owner = cmd.owner
            try:
                if isinstance(action, Gripper):
                    self._gripper(action, cmd.lease_ms)
                else:
                    self._move(action, cmd.speed_scale, cmd.lease_ms)
            except Refusal as exc:
                self.bus.count("rejected:" + exc.code)
                log.warning("command %d rejected: %s", cmd.command_id, exc)
                return self._reply(cmd, "rejected", str(exc), trace=trace)
            except DriverError as exc:
                self.bus.count("rejected:driver")
                log.warning("command %d failed in the driver: %s", cmd.command_id, exc)
                return self._reply(cmd, "rejected", str(exc), trace=trace)
            trace.append(Stamp(stage="arm_accepted", stamp_ns=time.time_ns()))
            if not cmd.wait:
                handed_off = True
                threading.Thread(target=self._settle_in_background, daemon=True).start()
                return self._reply(cmd, "accepted", trace=trace)
            try:
                done = self.driver.wait_settled(self.cfg.settle_timeout_s, self.cancel)
            except DriverError as exc:
                if self.cancel.is_set():
                    return self._reply(cmd, "rejected", f"halted: {self._halt_reason}",
                                       trace=trace)
                return self._reply(cmd, "rejected", str(exc), trace=trace)
            trace.append(Stamp(stage="arm_done", stamp_ns=done))
            return self._reply(cmd, "done", done_ns=done, trace=trace)
        finally:
            with self._lease_lock:
                if self._lease is not None and self._lease[0] == cmd.command_id:
                    self._lease = None
                    self._owner = ""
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

    def _gripper(self, g: Gripper, lease_ms: int) -> None:
        assert self.driver is not None
        if not 0.0 <= g.width_m <= self.cfg.max_gripper_m:
            raise Refusal(
                f"gripper width {g.width_m * 1e3:.1f} mm outside"
                f" [0, {self.cfg.max_gripper_m * 1e3:.0f}] mm",
                "out_of_range",
            )
        self.driver.set_gripper(g.width_m)

    def _move(self, action: MoveAbsolute | MoveRelative, speed_scale: float,
              lease_ms: int) -> None:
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
        quat = quat / np.linalg.norm(quat)
        box, extra = self.cfg.box, self.cfg.handling_boxes
        if not (box.contains(target) or any(b.contains(target) for _, b in extra)):
            also = "".join(f" and outside {name} [{np.round(b.lo, 3).tolist()},"
                           f" {np.round(b.hi, 3).tolist()}] m" for name, b in extra)  # fmt: skip
            raise Refusal(
                f"target {np.round(target, 4).tolist()} m is outside the working space"
                " and its safety margin"
                f" [{np.round(box.lo, 3).tolist()}, {np.round(box.hi, 3).tolist()}] m{also}",
                "outside_working_space",
            )  # fmt: skip
        q = self.driver.solve(target, quat)
        lo, hi = self.driver.joint_limits()
        margin = np.radians(self.cfg.joint_margin_deg)
        bad = np.nonzero((q < lo + margin) | (q > hi - margin))[0]
        if bad.size:
            j = int(bad[0])
            raise Refusal(
                f"joint {j + 1} would be at {np.degrees(q[j]):.1f} deg, within"
                f" {self.cfg.joint_margin_deg:.0f} deg of its limits"
                f" [{np.degrees(lo[j]):.0f}, {np.degrees(hi[j]):.0f}] deg", "joint_limit")
        cond = self.driver.condition(q)
        if cond > self.cfg.halt_condition:
            raise Refusal(
                f"target too close to a singularity: arm Jacobian condition {cond:.0f} >"
                f" {self.cfg.halt_condition:.0f}", "singularity")
        speed = self.cfg.max_speed_m_s * speed_scale
        if cond > self.cfg.slow_condition:
            # Slow down linearly from full speed at slow_condition to 10 % at halt_condition.
            span = self.cfg.halt_condition - self.cfg.slow_condition
            k = (cond - self.cfg.slow_condition) / span
            speed *= max(0.1, 1.0 - 0.9 * k)
            self.bus.count("slowed:singularity")
        self.driver.move_to(target, quat, speed, self.cfg.max_accel_m_s2, lease_ms=lease_ms)
