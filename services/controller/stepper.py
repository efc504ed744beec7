"""The actuation and measurement side of a controller's servo task, with cycle stamps.

:class:`ArmStepper` moves the hand (and waits until settled) and measures on a frame
captured after the motion; it keeps each cycle's stamps (the frame's trace, the
controller's own, the arm driver's reply trace) so that the cycle's latency splits by
stage (:func:`vservo.cell.latency.stage_times_ms`).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from protocol.messages import Features
from vservo.cell.latency import stage_times_ms
from vservo.errors import ServoError


class ArmStepper:
    def __init__(self, ctx: Any, task: str) -> None:
        self.ctx = ctx
        self.task = task
        self.done_ns = 0
        self.p_base_m = np.array(ctx.client.arm_state().p_tip_base_m)
        self._measure: dict[str, float] = {}
        self.cycles: list[dict[str, float]] = []
        """One dict of stamps (ns) per motion: the preceding measurement's and the move's."""

    def move_to(self, p: np.ndarray) -> np.ndarray:
        stamps = dict(self._measure)
        stamps["control"] = float(time.time_ns())
        reply = self.ctx.client.move_to(p)
        if reply.arm is None or reply.done_ns == 0:
            raise ServoError("the arm gave no settled state")
        for st in reply.header.trace:
            stamps[st.stage] = float(st.stamp_ns)
        stamps["arm_done"] = float(reply.done_ns)
        stamps["reply_rx"] = float(time.time_ns())
        self.cycles.append(stamps)
        self._measure = {}
        self.done_ns = reply.done_ns
        self.p_base_m = np.array(reply.arm.p_tip_base_m)
        return self.p_base_m

    def measure(self, kinds: tuple[str, ...] = ("hand_tip",)) -> Features:
        # Measure only on a frame captured after the last motion was done.
        f = self.ctx.client.measure(not_before_ns=self.done_ns, kinds=kinds)
        now = float(time.time_ns())
        if f.capture_ns < self.done_ns:
            raise ServoError("frame captured before the motion was done")
        self._measure = {st.stage: float(st.stamp_ns) for st in f.header.trace}
        self._measure["measured"] = now
        if self.cycles and "next_grab" not in self.cycles[-1] and "grab" in self._measure:
            self.cycles[-1]["next_grab"] = self._measure["grab"]
        return f

    def stages_ms(self) -> list[dict[str, float]]:
        """Per motion, the stage durations in ms."""
        return [stage_times_ms(c) for c in self.cycles]
